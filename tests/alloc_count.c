/* A heap-allocation counter for tests/test_allocations.py, preloaded (LD_PRELOAD) into a Python
 * process: it defines the kernel's weak probe wbc_alloc_probe, and counts every malloc, calloc,
 * realloc and aligned allocation made on the probing thread while the probe is on. glibc's
 * __libc_* entry points do the work, so the counter needs no dlsym. */
#include <stddef.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);

static __thread int probing = 0;
static long counted = 0;

void wbc_alloc_probe(int on) { probing = on; }
long wbc_alloc_count(void) { return counted; }

void *malloc(size_t n) { counted += probing; return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { counted += probing; return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { counted += probing; return __libc_realloc(p, n); }
void *memalign(size_t a, size_t n) { counted += probing; return __libc_memalign(a, n); }
void *aligned_alloc(size_t a, size_t n) { counted += probing; return __libc_memalign(a, n); }
int posix_memalign(void **p, size_t a, size_t n) {
  counted += probing;
  *p = __libc_memalign(a, n);
  return *p ? 0 : 12; /* ENOMEM */
}
