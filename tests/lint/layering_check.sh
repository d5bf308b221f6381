#!/usr/bin/env bash
# The dependency direction of DESIGN.md section 3, checked on the sources:
#   platform <- kernels <- runtime <- drivers <- sim_harness <- tools
# A file may include project headers of its own layer or a lower one only; the lean ECU
# process (tools/s2d_runtime, tools/app) may not include the simulator at all. The build
# enforces the same through include paths and link lines; this check names the offending
# line when someone works around them.
#   layering_check.sh SOURCE_DIR
set -u
src="$1"
layers=(platform kernels runtime drivers sim_harness tools)
rank() { local i; for i in "${!layers[@]}"; do [ "${layers[$i]}" = "$1" ] && echo "$i" && return; done; echo -1; }

violations=0
for i in "${!layers[@]}"; do
  layer="${layers[$i]}"
  [ -d "$src/$layer" ] || continue
  while IFS=: read -r file line text; do
    included=$(sed -E 's|.*[<"]s2d/([a-z_]+)/.*|\1|' <<<"$text")
    r=$(rank "$included")
    if [ "$r" -gt "$i" ]; then
      echo "$file:$line: $layer must not include $included ($text)"
      violations=$((violations + 1))
    fi
  done < <(grep -rnE '#include [<"]s2d/[a-z_]+/' "$src/$layer" --include='*.hpp' --include='*.cpp' --include='*.h' || true)
done
for lean in "$src/tools/s2d_runtime" "$src/tools/app"; do
  if grep -rnE '#include [<"]s2d/sim_harness/' "$lean" 2>/dev/null; then
    echo "the ECU process ($lean) must not include the simulator"
    violations=$((violations + 1))
  fi
done
if grep -nE 'target_link_libraries\(s2d-runtime[^)]*s2d_sim_harness' "$src/tools/CMakeLists.txt"; then
  echo "s2d-runtime must not link the simulator"
  violations=$((violations + 1))
fi
[ "$violations" -eq 0 ] && echo "layering holds" || exit 1
