#!/usr/bin/env bash
# Run a command with numpy's, torch's and MKL's SIMD kernels pinned to one x86-64 level, as on another CPU:
#
#   scripts/simd.sh LEVEL COMMAND [ARG ...]
#
# LEVEL: avx2       the AVX2 kernels (an AVX-512 CPU then computes as an AVX2-only CPU such as an AMD EPYC does)
#        x86-64-v2  the SSE4.2 kernels (no AVX at all)
#        other      the level below this CPU's own: avx2 on a CPU with AVX-512, x86-64-v2 otherwise (what CI's second
#                   pass runs, so that it computes with other kernels than the first on any machine)
#        native     nothing pinned
#
# The knobs (docs/setup.md, "Where results are exact"): numpy's NPY_DISABLE_CPU_FEATURES (numpy 2.4's names),
# torch's ATEN_CPU_CAPABILITY, MKL's MKL_CBWR (torch's BLAS). They must be set before the libraries load, hence a
# wrapper around the process rather than a setting inside it.
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: scripts/simd.sh avx2|x86-64-v2|other|native COMMAND [ARG ...]" >&2
  exit 2
fi
level="$1"
shift
if [ "$level" = other ]; then
  if grep -qw avx512f /proc/cpuinfo 2>/dev/null; then level=avx2; else level=x86-64-v2; fi
fi
case "$level" in
  avx2)
    export NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR" ATEN_CPU_CAPABILITY=avx2 MKL_CBWR=AVX2 ;;
  x86-64-v2)
    export NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR" ATEN_CPU_CAPABILITY=default \
      MKL_CBWR=SSE4_2 ;;
  native) ;;
  *)
    echo "scripts/simd.sh: unknown level '$level' (avx2, x86-64-v2, other or native)" >&2
    exit 2 ;;
esac
echo "simd: $level (NPY_DISABLE_CPU_FEATURES='${NPY_DISABLE_CPU_FEATURES:-}' ATEN_CPU_CAPABILITY=${ATEN_CPU_CAPABILITY:-}" \
  "MKL_CBWR=${MKL_CBWR:-})" >&2
exec "$@"
