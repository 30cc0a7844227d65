#!/usr/bin/env bash
# Builds the host emulation of cuda/softbody.cu (shim.h, driver.cpp): one library per
# arithmetic mode, with every kernel the CUDA loader names for it, into $1 (default
# ${TMPDIR:-/tmp}/softbody-host-emulation): libemu-parity.so, libemu-fast.so.
# g++ without contraction or fast maths, so parity mode does the contract's operations.
# __shared__ declarations become per-block storage (emu_shared<T, line>()).
# $EMU_KERNELS: more kernel instantiations, separated by ';' (e.g. shapes gpu_tune.py times).
# $EMU_DEFS: more -D options, after the loader's (e.g. -DSOFTBODY_BARRIER_SPINS=0u: the
# resident kernel's grid barrier times out, and the host takes the other path).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="${1:-${TMPDIR:-/tmp}/softbody-host-emulation}"
py="${PYTHON:-python}"
mkdir -p "$build"
sed -E 's/__shared__ ([A-Za-z_0-9]+) ([A-Za-z_0-9]+)(\[[^]]*\])?;/auto\& \2 = emu_shared<\1\3, __LINE__>();/' \
    "$repo/cuda/softbody.cu" > "$build/softbody_host.cu"
for mode in parity fast; do
    mkdir -p "$build/$mode"
    defs=$(cd "$repo" && "$py" - "$mode" "$build/$mode/kernels.inc" <<'PY'
import os, sys
from softbody.backends import cuda_loader as L
mode, inc = sys.argv[1], sys.argv[2]
names = list(L.kernel_names())
names += [n.strip() for n in os.environ.get("EMU_KERNELS", "").split(";") if n.strip() and n.strip() not in names]
if mode == L.EXTENDED_MODE:
    names += [n for n in L.extended_kernel_names() if n not in names]
with open(inc, "w") as f:
    f.writelines(f'E("{n}", {n})\n' for n in names)
print(" ".join(o for o in L.COMPILE_OPTIONS[mode] if o.startswith("-D")))
PY
)
    for d in ${EMU_DEFS:-}; do  # an option of $EMU_DEFS replaces the loader's
        defs=$(printf '%s\n' $defs | grep -v -- "^${d%%=*}=" | tr '\n' ' ')
    done
    g++ -O2 -ffp-contract=off -fno-fast-math -std=c++17 -shared -fPIC -fvisibility=hidden \
        -Wno-unknown-pragmas -include "$here/shim.h" -I "$build" -I "$build/$mode" -I "$repo/cuda" $defs ${EMU_DEFS:-} \
        "$here/driver.cpp" -o "$build/libemu-$mode.so.tmp"
    mv "$build/libemu-$mode.so.tmp" "$build/libemu-$mode.so"
done
echo "$build"
