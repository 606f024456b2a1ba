// rasr::CpuFeatures (rasr/cpu_features.hpp): the bf16 rule on given features, and cpuid against
// the kernel's view of this CPU. The backbone's precision check and the tools' --version use it.
#include <catch2/catch.hpp>

#include <fstream>
#include <string>

#include "rasr/cpu_features.hpp"

using rasr::CpuFeatures;

TEST_CASE("cpu features: bf16 needs usable AVX-512 and AVX512-BF16 or AMX-BF16") {
  CpuFeatures cpu;
  CHECK_FALSE(cpu.bf16());
  CHECK(cpu.summary() == "none of avx512f/bw/vl/dq, avx512_bf16, amx_bf16");
  cpu.avx512f = cpu.avx512bw = cpu.avx512vl = cpu.avx512dq = cpu.os_avx512 = true;
  CHECK_FALSE(cpu.bf16());  // AVX-512 without bf16 instructions
  CHECK(cpu.summary() == "avx512f avx512bw avx512vl avx512dq os-avx512");
  CpuFeatures with_bf16 = cpu, with_amx = cpu, no_os = cpu, no_dq = cpu;
  with_bf16.avx512_bf16 = true;
  with_amx.amx_bf16 = true;
  no_os.avx512_bf16 = true;
  no_os.os_avx512 = false;  // registers not saved by the OS: unusable
  no_dq.avx512_bf16 = true;
  no_dq.avx512dq = false;
  CHECK(with_bf16.bf16());
  CHECK(with_amx.bf16());
  CHECK_FALSE(no_os.bf16());
  CHECK_FALSE(no_dq.bf16());
}

TEST_CASE("cpu features: cpuid agrees with /proc/cpuinfo") {
#if !defined(__x86_64__) && !defined(__i386__)
  // No cpuid: nothing x86 is detected (/proc/cpuinfo may still be an x86 host's, under qemu-user).
  CHECK(CpuFeatures::detect().summary() == CpuFeatures{}.summary());
#else
  std::ifstream info("/proc/cpuinfo");
  std::string line;
  while (std::getline(info, line) && line.rfind("flags", 0) != 0) {
  }
  if (line.empty()) return;  // not Linux on x86: nothing to compare with
  line += " ";
  const CpuFeatures found = CpuFeatures::detect();
  CHECK(found.avx512f == (line.find(" avx512f ") != std::string::npos));
  CHECK(found.avx512bw == (line.find(" avx512bw ") != std::string::npos));
  CHECK(found.avx512vl == (line.find(" avx512vl ") != std::string::npos));
  CHECK(found.avx512dq == (line.find(" avx512dq ") != std::string::npos));
  CHECK(found.avx512_bf16 == (line.find(" avx512_bf16 ") != std::string::npos));
  CHECK(found.amx_bf16 == (line.find(" amx_bf16 ") != std::string::npos));
#endif
}
