#!/bin/sh
# No instance compiled for one kernel ISA can replace another at link time (docs/kernels.md,
# "Kernel ISA chosen at run time"): every weak or unique symbol (COMDAT: inline functions,
# template instances, their guards) defined by a per-ISA object must lie in that object's own
# namespace packtree::kernels::internal::isa_<isa> or in an anonymous namespace (internal
# linkage), and each object must define its entry points in its namespace.
# Usage: isa_symbols_test.sh NM OBJECT... (objects of the packtree_kernels_<isa> libraries).
set -u
nm=$1
shift
fails=0
for obj in "$@"; do
  isa=$(printf '%s\n' "$obj" | sed -n 's|.*packtree_kernels_\([a-z0-9]*\)\.dir/.*|\1|p')
  if [ -z "$isa" ]; then
    echo "FAIL: $obj is not in a packtree_kernels_<isa> object library"; fails=$((fails + 1))
    continue
  fi
  ns="packtree::kernels::internal::isa_$isa::"
  syms=$("$nm" -C --defined-only "$obj") || { echo "FAIL: $nm $obj"; exit 1; }
  # nm types: W/w/V/v weak, u unique global, i indirect function.
  weak=$(printf '%s\n' "$syms" | awk '$2 ~ /^[WwVvui]$/ { $1 = ""; $2 = ""; sub(/^  /, ""); print }')
  # DW.ref.__gxx_personality_v0 is a data word (the address of the C++ personality routine).
  leaks=$(printf '%s\n' "$weak" | grep -v -F "$ns" | grep -v -F "(anonymous namespace)" |
          grep -v -x -F "DW.ref.__gxx_personality_v0")
  if [ -n "$leaks" ]; then
    echo "FAIL: $obj ($isa) defines shared weak symbols outside $ns:"
    printf '%s\n' "$leaks"
    fails=$((fails + 1))
  fi
  entries=$(printf '%s\n' "$syms" | awk '$2 ~ /^[TW]$/' | grep -c -F "$ns")
  if [ "$entries" -eq 0 ]; then
    echo "FAIL: $obj ($isa) defines no entry point in $ns"; fails=$((fails + 1))
  fi
  echo "checked $obj ($isa): $entries entry points, $(printf '%s\n' "$weak" | grep -c .) weak symbols"
done
[ "$fails" -eq 0 ]
