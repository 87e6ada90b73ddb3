// Benchmark runner for binpick: Google Benchmark with repetitions, printing each benchmark's
// median and, for benchmarks registered with a baseline, the ratio of the medians measured in
// this same process (so that machine load affects both alike).
#include <cstdio>
#include <map>
#include <string>

#include <benchmark/benchmark.h>

#include "bench_util.hpp"

namespace binpick::bench {

std::vector<std::pair<std::string, std::string>>& Baselines() {
  static std::vector<std::pair<std::string, std::string>> pairs;
  return pairs;
}

namespace {

class MedianReporter : public benchmark::ConsoleReporter {
 public:
  MedianReporter() : ConsoleReporter(OO_Tabular) {}  // no colour codes in CI logs

  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.run_type == Run::RT_Aggregate && run.aggregate_name == "median") {
        // Real time per iteration in nanoseconds, whatever unit the benchmark prints in.
        medians_ns_[run.run_name.str()] =
            run.GetAdjustedRealTime() * 1e9 / benchmark::GetTimeUnitMultiplier(run.time_unit);
      }
    }
  }

  void PrintSummary() const {
    std::printf("\nmedians (real time per iteration):\n");
    for (const auto& [name, ns] : medians_ns_) {
      if (ns >= 1e6) {
        std::printf("  %-44s %12.1f ms\n", name.c_str(), ns * 1e-6);
      } else {
        std::printf("  %-44s %12.1f ns\n", name.c_str(), ns);
      }
    }
    std::printf("ratios of medians (same process):\n");
    for (const auto& [name, baseline] : Baselines()) {
      const auto a = medians_ns_.find(name);
      const auto b = medians_ns_.find(baseline);
      if (a == medians_ns_.end() || b == medians_ns_.end()) continue;
      std::printf("  %-44s %8.3g x %s\n", name.c_str(), a->second / b->second, baseline.c_str());
    }
  }

 private:
  std::map<std::string, double> medians_ns_;
};

}  // namespace
}  // namespace binpick::bench

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  binpick::bench::MedianReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  reporter.PrintSummary();
  benchmark::Shutdown();
  return 0;
}
