#pragma once

#include <string>
#include <utility>
#include <vector>

namespace binpick::bench {

/// (benchmark, baseline) pairs whose median ratio the runner prints; names as Google Benchmark
/// reports them (including the "/repeats:N" suffix when set in code).
std::vector<std::pair<std::string, std::string>>& Baselines();

/// Registers a ratio at static-initialisation time: `static RatioOf r("BM_A", "BM_B");`.
struct RatioOf {
  RatioOf(std::string benchmark, std::string baseline) {
    Baselines().emplace_back(std::move(benchmark), std::move(baseline));
  }
};

}  // namespace binpick::bench
