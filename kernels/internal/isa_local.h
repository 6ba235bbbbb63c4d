// PACKTREE_ISA_LOCAL_BEGIN / END wrap the inline functions and templates of the internal headers
// that the per-ISA units (kernels/CMakeLists.txt, PACKTREE_ISA_NS) include. Elsewhere they are
// empty; in a per-ISA unit they open an anonymous namespace, so that unit's copies (compiled with
// its -m flags) have internal linkage and the linker can never give them to another unit, nor
// another unit's copies to it (docs/kernels.md, "Kernel ISA chosen at run time").
#pragma once

#if defined(PACKTREE_ISA_NS)
#define PACKTREE_ISA_LOCAL_BEGIN namespace {
#define PACKTREE_ISA_LOCAL_END }
#else
#define PACKTREE_ISA_LOCAL_BEGIN
#define PACKTREE_ISA_LOCAL_END
#endif
