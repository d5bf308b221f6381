// A deliberate bug for the sanitizer build it is compiled in: proves that the sanitizer is
// really active in CI, so a green TSan or ASan run means something. Registered only in the
// sanitizer presets, where the test passes when the sanitizer's report appears.

#include <cstdio>
#include <cstdlib>
#include <thread>

namespace {
int g_shared = 0;  // written by two threads without synchronisation (TSan)
}

int main() {
#if defined(__SANITIZE_THREAD__)
  std::thread a([] { for (int i = 0; i < 1000; ++i) ++g_shared; });
  std::thread b([] { for (int i = 0; i < 1000; ++i) ++g_shared; });
  a.join();
  b.join();
  std::printf("%d\n", g_shared);
#elif defined(__SANITIZE_ADDRESS__)
  // Use after free: only ASan sees it (UBSan's bounds checks would catch an overflow first).
  // volatile: the store must happen, or the compiler may drop it with the dead allocation.
  auto* buffer = static_cast<volatile char*>(std::malloc(8));
  std::free(const_cast<char*>(buffer));
  buffer[0] = 1;
#endif
  return 0;
}
