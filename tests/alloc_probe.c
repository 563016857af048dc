/* A heap-allocation counter for the tests (tests/test_core_alloc.py): preloaded into a test's
 * subprocess (LD_PRELOAD), it forwards every allocation to glibc and counts those made between
 * motorik_alloc_probe_start() and motorik_alloc_probe_stop(); the core's
 * SkillCore.tick_counting_allocations calls the two around its tick. */
#define _GNU_SOURCE
#include <stddef.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);

static volatile int counting;
static volatile long count;

void motorik_alloc_probe_start(void) { count = 0; counting = 1; }
long motorik_alloc_probe_stop(void) { counting = 0; return count; }

void *malloc(size_t n) { if (counting) ++count; return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { if (counting) ++count; return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { if (counting) ++count; return __libc_realloc(p, n); }
void *memalign(size_t a, size_t n) { if (counting) ++count; return __libc_memalign(a, n); }
void *aligned_alloc(size_t a, size_t n) { if (counting) ++count; return __libc_memalign(a, n); }
int posix_memalign(void **p, size_t a, size_t n) {
  if (counting) ++count;
  *p = __libc_memalign(a, n);
  return *p ? 0 : 12; /* ENOMEM */
}
