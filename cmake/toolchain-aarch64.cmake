# Cross build for AArch64 ECUs with Debian's g++-aarch64-linux-gnu, against the arm64 packages
# of Debian multiarch (dpkg --add-architecture arm64; libhwy-dev:arm64, libgtest-dev:arm64).
# Tests run under qemu-aarch64 from qemu-user-static; the arm64 loader and libraries that
# multiarch installs on the host are found without a sysroot.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64-static)
# Headers are shared between architectures under /usr/include; libraries and CMake package
# files are per architecture under /usr/lib/aarch64-linux-gnu.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
