# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The vendored simulation_interfaces (upstream 1.5.1, the Jazzy release, commit a3c60ff).

Its files are upstream's byte for byte; every type hash the build generated equals the RIHS01
hash ``rosbags`` computes from the same definitions; the Python types serialise, and a service
of one type answers a client in another process over DDS.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import sys

from ament_index_python.packages import get_package_share_directory
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Twist, Vector3
from harness import call, ROOT
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.interfaces import Nodetype
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import EntityState, Result, SimulationState
from simulation_interfaces.srv import GetEntityState, StepSimulation
from std_msgs.msg import Header

PACKAGE = 'simulation_interfaces'
SOURCE = os.path.join(ROOT, 'src', PACKAGE)
#: sha256 of every file of upstream's tag 1.5.1 (git show a3c60ff:PATH | sha256sum).
UPSTREAM_SHA256 = {
    'CHANGELOG.rst': '1a07efda14df9ccc0c696968724d6e2582a1ac43e6521f2ceeb5242377369862',
    'CMakeLists.txt': '0a60ef8fa6665ffda650e38e0289f2d4cf924db150c6dda7bedb9265e042606d',
    'LICENSE': 'c71d239df91726fc519c6eb72d318ec65820627232b2f796219e87dcf35d0ab4',
    'README.md': 'ed818250e933472bef688b888a7983b88538ef0e0c120aee435d8b4ef4e608a1',
    'action/SimulateSteps.action':
        'aa0bc6ce60cac627f62a74b73e81e85a16fcdb316891f26f3a7fbad8c2971fb1',
    'msg/Bounds.msg': 'a3d0be36cee7519c6b8bcbbdf521485936d8fcf2d8a1c4303ec5c91b36afbdfb',
    'msg/EntityCategory.msg': '4a2ee319fd4c6434b96a609354403fc5c8d6ddd4867caa68964494a1a8fac20f',
    'msg/EntityFilters.msg': '82def8ec62e6d67a259be3206aa1ff91184b02492bab29cf64977fcae41f2d74',
    'msg/EntityInfo.msg': 'a62a334a965baec0243eef05087173039ec8720cb18146794596daea750448d8',
    'msg/EntityState.msg': 'eae90d9b39d6e677cb4e164830fa06dfe0b2024dc19197517bcb284d37da7c93',
    'msg/NamedPose.msg': '026cdd30cd375d71c0fc6d863354473a37e56923ce6efd1174db5cf59e389b3f',
    'msg/Resource.msg': 'c8c09233de7fbfaac2bd40b977908bfe8dfc37f834425c56d536b38f2e5d3d2b',
    'msg/Result.msg': '85535938fe4f17382c0870030f8959d72001b7d6b90c429f2987d40247f3f4f5',
    'msg/SimulationState.msg': '31624be4a8b6af6888cbaca0b9a0800aaa9b3678b6429e99aadcd18627c4e5d3',
    'msg/SimulatorFeatures.msg':
        'c618186f25e011c5462475cd3107c83b08ae0e8237dc2b4e2a15c5d3f2065d2e',
    'msg/SpawnEntity.msg': '45db19b38ac54bdd62bf5d186565267209f7ca098a43e3574c0a5666e3fb87bf',
    'msg/SpawnResult.msg': '116a1cd6b9df30fe4412aab132d04c8654f3992d359ad5b1791ced21b2d40ff1',
    'msg/Spawnable.msg': '77569011b11260792a394203a4fa8f1ffdc7ec4ee097b0f8179f337ea200a18f',
    'msg/TagsFilter.msg': '8728ce945c430541ab5345927165d8012c13708a2cab079c9c773404005b5144',
    'msg/WorldResource.msg': '7285ee5879a58046941f2aaff1056853ccfbb535617ad436486810c27e1c46c3',
    'package.xml': 'dae2e79675a4cf2a8ec7fe0ad5a2d3986f841a9f82a2d3ab34a358b09acd3cc0',
    'srv/DeleteEntity.srv': '85c2cd544cf51d1f0224ea72bb939f3ae2f6b84627e66c6684b8311a47a65a12',
    'srv/GetAvailableWorlds.srv':
        'cf6d63a39fc098b58d7e8915454cd873293678c5e00604270a081ec38b956627',
    'srv/GetCurrentWorld.srv': '969da224c615bafb5d625ef871c54359643b0ec0d098b2c1b328bd0929acc989',
    'srv/GetEntities.srv': '58fb3888eb8268f3eb894815e33183fa3cfbabbf56e7f1611b8568d9d638f190',
    'srv/GetEntitiesStates.srv':
        '61756084de3327721e0240dcc75818fc9fe15f8a152e58ef1b7fe4a0bc2803bb',
    'srv/GetEntityBounds.srv': 'e9cd28c4ab9c4a4f5ed18e3e99af58d0949c23943b1e8ccc69facd9ccdf35ae3',
    'srv/GetEntityInfo.srv': '2defc62b4f393d889e419e32999c99aa20d1b3f5d553721b029c3c1b0076ea4f',
    'srv/GetEntityState.srv': 'ba4d05270ea30c7cd3d8edfdc5387f003f28a6918e5541a1c64a3f842b8265bc',
    'srv/GetNamedPoseBounds.srv':
        'e37625f43991195c2b109d7f2f9096f073c5aebbe0ca95c2f65512b15d34c676',
    'srv/GetNamedPoses.srv': 'd346f743778369c14f29db79c65504c398778923e9be7ba0421386968315e83c',
    'srv/GetSimulationState.srv':
        '18109443f51f7352e82d6583192aac821774c4d7f78f246605b467e0ce65b653',
    'srv/GetSimulatorFeatures.srv':
        '61f298688e201f1dea456ee0f08e785e8d0e646692b4fd3561e8122dca508650',
    'srv/GetSpawnables.srv': 'b3d5712132c24d11c66784bc68715c04ba69ccb7b8ac84aca4bdf2a25afc4640',
    'srv/LoadWorld.srv': '82744acd111fa64308b7ee02c72b56aedd29c0fec090fa61be46a8dac3237985',
    'srv/ResetSimulation.srv': 'ba46f990b3c6b589feda5217a4cf5ae877324af5c8b95e565d3b32b3dedaf9d8',
    'srv/SetEntityInfo.srv': 'bae6ba035eefe6f876488e05c7b4c2670806c8bfd9006089c99fa7b48e73e630',
    'srv/SetEntityState.srv': '79f2acd2a731bafb66834b27917760713aa35c42d5c94cecebdb1b0ec0bbaa2b',
    'srv/SetSimulationState.srv':
        '3cb6d170c9b46a0a63de460bb76713d82188ad4e8956c56ad4a7e6f0e695a5ea',
    'srv/SpawnEntities.srv': '1c001d96800cbfa24cf2f1647a584214f724e376c264b97bb3cc32f4f300f1f6',
    'srv/SpawnEntity.srv': 'db47850759a0d13137ae6ac55f591453568b6c3bda59698321b70ccc4caaa487',
    'srv/StepSimulation.srv': '22fcbf9c325cd020f0fef4e4315415706576418d5fcbc239feb21b56b0ba386a',
    'srv/UnloadWorld.srv': '248abc4f79bbc7cef956f1d40d12b72516ebe1044c671b9d15b100391ec3fe67',
}
#: 'msg/Result', 'srv/GetEntityState', 'action/SimulateSteps', ...: every interface upstream has.
INTERFACES = sorted(os.path.splitext(path)[0] for path in UPSTREAM_SHA256
                    if path.startswith(('msg/', 'srv/', 'action/')))
SEPARATOR = re.compile(r'^---[ \t]*$', re.MULTILINE)  # between the parts of a .srv / .action
UUID = 'unique_identifier_msgs/msg/UUID'


def vendored_files() -> set[str]:
    """Every file under src/simulation_interfaces, relative to it."""
    return {os.path.relpath(os.path.join(folder, name), SOURCE)
            for folder, _, names in os.walk(SOURCE) for name in names}


def test_the_vendored_files_are_upstream_byte_for_byte():
    assert vendored_files() == set(UPSTREAM_SHA256)  # none missing, none added
    for path, digest in UPSTREAM_SHA256.items():
        with open(os.path.join(SOURCE, path), 'rb') as stream:
            assert hashlib.sha256(stream.read()).hexdigest() == digest, path


def test_the_build_generated_every_interface():
    share = get_package_share_directory(PACKAGE)
    built = {os.path.splitext(os.path.relpath(os.path.join(folder, name), share))[0]
             for kind in ('msg', 'srv', 'action')
             for folder, _, names in os.walk(os.path.join(share, kind))
             for name in names if name.endswith('.json')}
    assert built == set(INTERFACES)
    assert len(INTERFACES) == 15 + 22 + 1


# The definitions as rosbags types. rosbags parses .msg text only, so each part of a .srv or
# .action is parsed as a message of this package (where its unqualified field types resolve)
# and renamed; the wrapper types rosidl adds (service events, the action's goal services and
# feedback message, the service and action types themselves) are built here as rosidl does.

def parsed_fields(text: str) -> tuple[list, list]:
    """(constants, fields) of one message text, its unqualified types taken from PACKAGE."""
    alias = f'{PACKAGE}/msg/Part'
    return get_types_from_msg(text, alias)[alias]


def nested(type_name: str) -> tuple:
    return (Nodetype.NAME, type_name)


def base(type_name: str) -> tuple:
    return (Nodetype.BASE, (type_name, 0))


def at_most_one(type_name: str) -> tuple:
    return (Nodetype.SEQUENCE, (nested(type_name), 1))


def service_types(name: str, request: tuple[list, list], response: tuple[list, list]) -> dict:
    """Return the types of service ``name``: request, response, event and the service."""
    return {
        f'{name}_Request': request,
        f'{name}_Response': response,
        f'{name}_Event': ([], [('info', nested('service_msgs/msg/ServiceEventInfo')),
                               ('request', at_most_one(f'{name}_Request')),
                               ('response', at_most_one(f'{name}_Response'))]),
        name: ([], [('request_message', nested(f'{name}_Request')),
                    ('response_message', nested(f'{name}_Response')),
                    ('event_message', nested(f'{name}_Event'))]),
    }


def action_types(name: str, goal: tuple, result: tuple, feedback: tuple) -> dict:
    """Return the types of action ``name``: parts, goal services, feedback message, action."""
    send_goal = service_types(
        f'{name}_SendGoal', ([], [('goal_id', nested(UUID)), ('goal', nested(f'{name}_Goal'))]),
        ([], [('accepted', base('bool')), ('stamp', nested('builtin_interfaces/msg/Time'))]))
    get_result = service_types(
        f'{name}_GetResult', ([], [('goal_id', nested(UUID))]),
        ([], [('status', base('int8')), ('result', nested(f'{name}_Result'))]))
    feedback_message = ([], [('goal_id', nested(UUID)),
                             ('feedback', nested(f'{name}_Feedback'))])
    return {
        f'{name}_Goal': goal, f'{name}_Result': result, f'{name}_Feedback': feedback,
        **send_goal, **get_result, f'{name}_FeedbackMessage': feedback_message,
        name: ([], [('goal', nested(f'{name}_Goal')), ('result', nested(f'{name}_Result')),
                    ('feedback', nested(f'{name}_Feedback')),
                    ('send_goal_service', nested(f'{name}_SendGoal')),
                    ('get_result_service', nested(f'{name}_GetResult')),
                    ('feedback_message', nested(f'{name}_FeedbackMessage'))]),
    }


def definition_types(interface: str, text: str) -> dict:
    """Return the rosbags types of one definition, e.g. ('srv/GetEntityState', its text)."""
    name = f'{PACKAGE}/{interface}'
    parts = [parsed_fields(part) for part in SEPARATOR.split(text)]
    if interface.startswith('msg/'):
        return {name: parts[0]}
    if interface.startswith('srv/'):
        return service_types(name, *parts)
    return action_types(name, *parts)


def as_rosidl_hashes_it(field_type: tuple) -> tuple:
    """Return a rosbags field type as rosidl hashes it: a .msg ``char`` is a ``uint8`` there.

    rosbags 0.11.9 hashes ``char`` as RIHS01's char type, so its hash of the Jazzy
    ``service_msgs/msg/ServiceEventInfo`` (``char[16] client_gid``), which every service event
    embeds, differs from the one the service_msgs wheel ships.
    """
    kind, rest = field_type
    if kind == Nodetype.BASE and rest[0] == 'char':
        return (kind, ('uint8', rest[1]))
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return (kind, (as_rosidl_hashes_it(rest[0]), rest[1]))
    return field_type


@pytest.fixture(scope='module')
def store():
    """Build a rosbags store of the Jazzy types and the vendored ones, as rosidl hashes them."""
    types = dict(get_typestore(Stores.ROS2_JAZZY).fielddefs)
    # rosbags 0.11.9 does not ship simulation_interfaces; one that does: compare with it too.
    assert not any(name.startswith(f'{PACKAGE}/') for name in types)
    for interface in INTERFACES:
        path = os.path.join(SOURCE, interface + '.' + interface.split('/')[0])
        with open(path) as stream:
            types.update(definition_types(interface, stream.read()))
    typestore = get_typestore(Stores.EMPTY)
    typestore.register({name: (constants, [(field, as_rosidl_hashes_it(field_type))
                                           for field, field_type in fields])
                        for name, (constants, fields) in types.items()})
    return typestore


def built_type_hashes(interface: str) -> dict[str, str]:
    """{type name: RIHS01 hash} from the build's share/simulation_interfaces/INTERFACE.json."""
    path = os.path.join(get_package_share_directory(PACKAGE), f'{interface}.json')
    with open(path) as stream:
        return {h['type_name']: h['hash_string'] for h in json.load(stream)['type_hashes']}


@pytest.mark.parametrize('interface', INTERFACES)
def test_every_built_type_hash_equals_the_one_rosbags_computes(interface, store):
    hashes = built_type_hashes(interface)
    assert hashes[f'{PACKAGE}/{interface}'].startswith('RIHS01_')
    for type_name, value in hashes.items():  # the interface, its parts and all it embeds
        assert value == store.hash_rihs01(type_name), type_name


def test_a_service_hash_covers_its_request_response_and_event():
    hashes = built_type_hashes('srv/GetEntityState')
    parts = {t for t in hashes if t.startswith(f'{PACKAGE}/srv/')}
    assert parts == {f'{PACKAGE}/srv/GetEntityState{suffix}'
                     for suffix in ('', '_Request', '_Response', '_Event')}
    assert {f'{PACKAGE}/msg/EntityState', 'geometry_msgs/msg/Accel'} <= set(hashes)


def entity_state_response() -> GetEntityState.Response:
    half_yaw = 0.3  # [rad]
    state = EntityState(
        header=Header(stamp=Time(sec=12, nanosec=500_000_000), frame_id='world'),
        pose=Pose(position=Point(x=1.5, y=-2.0, z=0.25),
                  orientation=Quaternion(z=math.sin(half_yaw), w=math.cos(half_yaw))),
        twist=Twist(linear=Vector3(x=0.4), angular=Vector3(z=-0.1)))
    return GetEntityState.Response(result=Result(result=Result.RESULT_OK), state=state)


def test_messages_round_trip_through_rclpy_serialisation(store):
    goal = SimulateSteps.Goal(steps=250)
    feedback = SimulateSteps.Feedback(completed_steps=100, remaining_steps=150)
    response = entity_state_response()
    for message in (goal, feedback, response):
        assert deserialize_message(serialize_message(message), type(message)) == message
    decoded = store.deserialize_cdr(serialize_message(response),
                                    f'{PACKAGE}/srv/GetEntityState_Response')
    assert decoded.result.result == Result.RESULT_OK == 1
    assert decoded.state.header.frame_id == 'world'
    assert decoded.state.header.stamp.nanosec == 500_000_000
    assert decoded.state.pose.position.y == -2.0
    assert decoded.state.twist.angular.z == pytest.approx(-0.1)
    assert store.deserialize_cdr(serialize_message(goal),
                                 f'{PACKAGE}/action/SimulateSteps_Goal').steps == 250


def test_the_upstream_constants_and_defaults_are_in_the_python_types():
    assert SimulationState.STATE_PAUSED == 2 and Result.RESULT_NOT_FOUND == 2
    assert StepSimulation.Request().steps == 1  # 'uint64 steps 1'


SERVER = """
import rclpy
from simulation_interfaces.msg import Result
from simulation_interfaces.srv import GetEntityState


def answer(request, response):
    if request.entity == 'robot1':
        response.result.result = Result.RESULT_OK
        response.state.header.frame_id = 'world'
        response.state.pose.position.x = 1.5
    else:
        response.result.result = Result.RESULT_NOT_FOUND
        response.result.error_message = f'no entity {request.entity}'
    return response


rclpy.init()
node = rclpy.create_node('simulation_interfaces_server')
node.create_service(GetEntityState, '/siminterfaces_check/get_entity_state', answer)
rclpy.spin(node)
"""


def test_a_service_in_another_process_answers_a_client(ros_env, test_node, tmp_path):
    log_path = tmp_path / 'server.log'
    with open(log_path, 'w') as log:
        server = subprocess.Popen([sys.executable, '-c', SERVER], env=ros_env, stdout=log,
                                  stderr=subprocess.STDOUT)
    try:
        client = test_node.create_client(GetEntityState, '/siminterfaces_check/get_entity_state')
        found = call(test_node, client, GetEntityState.Request(entity='robot1'), 20.0,
                     idempotent=True)
        missing = call(test_node, client, GetEntityState.Request(entity='robot9'), 10.0,
                       idempotent=True)
    except AssertionError as error:
        raise AssertionError(f'{error}\nserver output:\n{log_path.read_text()}') from error
    finally:
        server.kill()
        server.wait(5)
    assert found.result.result == Result.RESULT_OK
    assert (found.state.header.frame_id, found.state.pose.position.x) == ('world', 1.5)
    assert missing.result.result == Result.RESULT_NOT_FOUND
    assert missing.result.error_message == 'no entity robot9'
