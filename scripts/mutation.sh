#!/usr/bin/env bash
# Mutation testing of the pure layers with mutmut (slow: not part of CI or scripts/test.sh).
#
#   scripts/mutation.sh [MODULE ...]
#
# MODULE is a path under the package, e.g. models, friction.py, actuators.py (default: models
# actuators.py friction.py simulation.py integrators.py). The run happens in a scratch tree
# (MR_MUTATION_DIR, default /tmp/mr_dynamics_mutation) holding a copy of the package and the unit
# tests, so the repository's files are never touched. It prints the kill rate and every mutant
# that survived; `cd $MR_MUTATION_DIR && mutmut show NAME` shows one. MR_MUTATION_JOBS sets the
# number of parallel workers (default 1: the machine is shared).
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_ensure_venv

work=${MR_MUTATION_DIR:-/tmp/mr_dynamics_mutation}
jobs=${MR_MUTATION_JOBS:-1}
modules=("$@")
[[ ${#modules[@]} -gt 0 ]] || modules=(models actuators.py friction.py simulation.py integrators.py)

package="$MR_ROOT/src/mr_dynamics/mr_dynamics"
only_mutate=()
for module in "${modules[@]}"; do
  module=${module%/}
  if [[ -d "$package/$module" ]]; then
    only_mutate+=("\"mr_dynamics/$module/*\"")
  elif [[ -f "$package/$module" ]]; then
    only_mutate+=("\"mr_dynamics/$module\"")
  else
    mr_log "no module $module under src/mr_dynamics/mr_dynamics"
    exit 2
  fi
done

mr_log "mutating ${modules[*]} in $work with $jobs worker(s)"
rm -rf "$work"
mkdir -p "$work/test"
cp -r "$package" "$work/mr_dynamics"
cp -r "$MR_ROOT/test/unit" "$MR_ROOT/test/conftest.py" "$work/test/"
cp "$MR_ROOT/README.md" "$work/"
find "$work" -name __pycache__ -prune -exec rm -rf {} +
cp "$MR_ROOT/scripts/mutation.toml" "$work/pyproject.toml"
# only_mutate belongs to [tool.mutmut]: insert it right under the table header.
sed -i "s|^\[tool.mutmut\]$|[tool.mutmut]\nonly_mutate = [$(IFS=,; echo "${only_mutate[*]}")]|" \
  "$work/pyproject.toml"

cd "$work"
# The package must come from the scratch tree (mutmut puts mutants/ first on sys.path); the
# venv's .pth entry for the repository's copy comes later on the path and is shadowed.
"$MR_VENV/bin/python" -m mutmut run --max-children "$jobs" > mutmut-run.log 2>&1 || {
  tail -n 40 mutmut-run.log >&2
  mr_log "mutmut run failed (log: $work/mutmut-run.log)"
  exit 1
}
"$MR_VENV/bin/python" -m mutmut export-cicd-stats > /dev/null
"$MR_VENV/bin/python" - <<'EOF'
import json

stats = json.load(open('mutants/mutmut-cicd-stats.json', encoding='utf-8'))
# A timeout or a crash is detected too; a mutant no test runs is not killed.
detected = stats['killed'] + stats['timeout'] + stats['segfault']
undetected = stats['survived'] + stats['no_tests'] + stats['suspicious']
rate = 100.0 * detected / (detected + undetected) if detected + undetected else 0.0
print(f'mutants: {stats["total"]}; killed {stats["killed"]}, timeout {stats["timeout"]}, '
      f'segfault {stats["segfault"]}; survived {stats["survived"]}, no tests '
      f'{stats["no_tests"]}, suspicious {stats["suspicious"]}; skipped {stats["skipped"]}')
print(f'kill rate: {rate:.1f} % ({detected} of {detected + undetected})')
EOF
echo 'mutants not killed (mutmut show NAME in the scratch tree for the diff):'
"$MR_VENV/bin/python" -m mutmut results
