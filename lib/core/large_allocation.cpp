// The global allocation function, replaced for every program that links this library: blocks of 4 MiB or more are
// aligned to 2 MiB and advised as transparent huge pages before anything touches them. The tools fill buffers of
// hundreds of MB (transport rows, edit rows, images, mapped sections copied out), and each first touch of a 4 KiB
// page is a page fault; on a virtual machine whose hypervisor shadows page tables such a fault costs far more than
// its share of one 2 MiB fault (DESIGN §6). Smaller blocks take the C library's path unchanged. The memory is the C
// library's (aligned_alloc or malloc), so the standard operator delete (free) releases either kind, and the bytes a
// program computes do not depend on where its memory came from.
#include <sys/mman.h>

#include <cstdlib>
#include <new>

namespace {

constexpr std::size_t kHugePage = std::size_t(2) << 20;
constexpr std::size_t kLargeBlock = std::size_t(4) << 20;

void* allocate(std::size_t size) {
  if (size >= kLargeBlock) {
    std::size_t rounded = (size + kHugePage - 1) & ~(kHugePage - 1);
    if (void* p = std::aligned_alloc(kHugePage, rounded)) {
      madvise(p, rounded, MADV_HUGEPAGE);  // advice only: where the kernel cannot, the pages stay small
      return p;
    }
  }
  return std::malloc(size == 0 ? 1 : size);
}

}  // namespace

__attribute__((visibility("default"))) void* operator new(std::size_t size) {
  while (true) {
    if (void* p = allocate(size)) return p;
    std::new_handler handler = std::get_new_handler();
    if (!handler) throw std::bad_alloc();
    handler();
  }
}
