// td3_vs_torch: the C++ half of bench/td3_vs_torch.py. Times full TD3 iterations of Td3Learner
// (trainer/nn/include/amorph/nn/td3_update.h) on the paper networks: both critics every
// iteration, the actor and the three targets every second one.
// The networks and TD3 settings are the trainer's "paper" preset of --arch
// (amorph::trainer::preset_config, the one definition `amorph train` uses):
//   transformer  the AMORPHEUS paper networks, Adam 1e-4, clip 0.1 (the AM scripts);
//   smp          SMP at the SMP scripts' size (msg 32, up 64, bases 400-300, both ways,
//                max_children from the body) on the body --parents (the walker
//                -1,0,1,2,0,4,5), the twin critic one network with two Q heads; Adam 1e-4, no
//                clipping (the SMP scripts' grad_clipping_value -1);
//   nervenet     NerveNet at the original's size (hidden 64, 4 propagation steps, MLPs 64-64)
//                on the morphology graph of --parents, two critic networks; Adam 1e-4, clip
//                0.1 (the AM scripts' TD3, which amorph trains NerveNet with).
//
// Method: threads pinned (thread i to the i-th CPU of --cpus), --warmup untimed iterations, then
// --pairs timed pairs of iterations (an even one with the actor step and an odd one without);
// each sample is the pair's time / 2, so the median is a per-iteration average over the
// actor/no-actor cycle.
// Under mpirun (a build with MPI): the iteration is split over the ranks as `mpirun amorph
// train` splits it (docs/scale.md), rank r's threads pinned after rank r-1's on --cpus; rank 0
// prints, adding the ranks, the chunk count, the phases (chunks, exchange, update) and the bytes
// each rank receives per iteration. The batches cycle through 4 fixed random ones; the smoothing noise is
// drawn inside the timed region, as the reference draws it.
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "amorph/body_graph.h"
#include "amorph/clock.h"
#include "amorph/nn/td3_update.h"
#include "amorph/trainer/train_config.h"
#ifdef AMORPH_HAVE_MPI
#include "amorph/mpi/world.h"
#endif
#include "args.h"
#include "json.h"
#include "percentiles.h"

namespace {

using amorph::cli::ArgParser;
using amorph::cli::Json;
using amorph::cli::percentiles;
using namespace amorph::nn;
using amorph::NetworkConfig;
using amorph::SmpConfig;

double clock_ms(clockid_t clock) {
  timespec ts;
  clock_gettime(clock, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
double now_ms() { return amorph::monotonic_ns() * 1e-6; }
// CPU time of every thread of the process: on a shared machine it shows the work done, where
// the wall clock also shows the time the scheduler gave to others.
double cpu_ms() { return clock_ms(CLOCK_PROCESS_CPUTIME_ID); }

struct Batch {
  std::vector<float> state, action, reward, not_done, next_state;
};

// A fixed amount of scalar work (about 50 ms), the same on every thread.
double burn() {
  volatile double sink = 0;
  double x = 0;
  for (long i = 0; i < 60000000; ++i) x += static_cast<double>(i) * 1e-9;
  sink = x;
  return sink;
}

// How many cores' worth of time the machine gives this process right now with `threads` busy
// threads: threads x (one burn alone) / (threads burns at once), each pinned like the benchmark.
// 1.0 means a second thread buys nothing (a shared or quota-limited machine); it should be near
// `threads` on an idle one. Printed beside the timings so that they can be read correctly.
double parallel_capacity(int threads, const std::vector<int>& cpus) {
  if (threads < 2) return 1.0;
  const double t0 = now_ms();
  burn();
  const double alone = now_ms() - t0;
  std::vector<std::thread> workers;
  const double t1 = now_ms();
  for (int i = 0; i < threads; ++i)
    workers.emplace_back([i, &cpus] {
      if (!cpus.empty()) amorph::pin_this_thread(cpus[i % cpus.size()]);
      burn();
    });
  for (std::thread& w : workers) w.join();
  return threads * alone / (now_ms() - t1);
}

}  // namespace

int main(int argc, char** argv) {
  ArgParser args("td3_vs_torch",
                 "Time full TD3 iterations of the C++ trainer (the paper preset of the "
                 "transformer, SMP or NerveNet); bench/td3_vs_torch.py runs this beside PyTorch.",
                 "Output: median, p90, p99 and max milliseconds per iteration (each sample the\n"
                 "mean of one even and one odd iteration); with --json one line with keys\n"
                 "impl, arch, threads, batch, limbs, pairs, median_ms, p90_ms, p99_ms, max_ms,\n"
                 "mean_ms, cpu_ms (CPU time of all threads per iteration), parallel_capacity\n"
                 "(cores' worth of time the machine gave to that many busy threads just before),\n"
                 "ranks, chunks, chunks_ms, exchange_ms, update_ms (the phases' medians) and\n"
                 "received_bytes (per rank and iteration). Under mpirun the ranks share each\n"
                 "iteration as mpirun amorph train does; rank 0 prints.");
  args.option("--threads", "T", "threads (the batch is split across them)", "1");
  args.option("--cpus", "C[,C...]",
              "CPUs to pin thread i to (the i-th, cycling); empty: no pinning", "0,1");
  args.option("--batch", "B", "samples per batch", "100");
  args.option("--limbs", "L", "limbs per sample", "7");
  args.option("--pairs", "P", "timed pairs of iterations", "50");
  args.option("--warmup", "W", "untimed iterations first", "10");
  args.option("--seed", "S", "network and data seed", "1");
  args.option("--arch", "A", "transformer, smp or nervenet", "transformer");
  args.option("--parents", "P[,P...]",
              "smp, nervenet: the body's graph, one parent per limb (--limbs must be its length)",
              "-1,0,1,2,0,4,5");
  args.flag("--json", "one JSON line");
  if (!args.parse(argc, argv)) return args.exit_code();
  const long long threads = args.integer("--threads"), batch = args.integer("--batch"),
                  limbs = args.integer("--limbs"), pairs = args.integer("--pairs"),
                  warmup = args.integer("--warmup"), seed = args.integer("--seed");
  std::vector<long long> cpus_in;
  if (!args.str("--cpus").empty()) cpus_in = args.integer_list("--cpus");
  const std::vector<long long> parents_in = args.integer_list("--parents");
  const std::string arch = args.str("--arch");
  if (args.failed()) return 2;
  std::optional<amorph::trainer::TrainConfig> preset = amorph::trainer::preset_config("paper", arch);
  if (!preset) return args.usage_error("--arch must be transformer, smp or nervenet");
  NetworkConfig actor_config = preset->actor;
  const bool graph = actor_config.needs_graph();
  if (graph && static_cast<long long>(parents_in.size()) != limbs)
    return args.usage_error("--arch " + arch + ": --limbs " + std::to_string(limbs) +
                            " but --parents has " + std::to_string(parents_in.size()) +
                            " entries");
  if (threads < 1 || threads > 64) return args.usage_error("--threads must be in 1..64");
  if (batch < threads || batch > 100000) return args.usage_error("--batch must be in threads..1e5");
  if (limbs < 1 || limbs > 64) return args.usage_error("--limbs must be in 1..64");
  if (pairs < 1 || warmup < 0) return args.usage_error("--pairs must be >= 1, --warmup >= 0");
  std::unique_ptr<Collective> world;
#ifdef AMORPH_HAVE_MPI
  std::string mpi_error;
  world = amorph::mpi::join_launched_world(&mpi_error);
  if (!world && amorph::mpi::launched_by_mpi()) {
    std::fprintf(stderr, "td3_vs_torch: MPI: %s\n", mpi_error.c_str());
    return 1;
  }
#endif
  const int rank = world ? world->rank() : 0, ranks = world ? world->size() : 1;
  // Rank r's threads come after rank r-1's on the list.
  std::vector<int> cpus;
  for (size_t i = 0; i < cpus_in.size(); ++i)
    cpus.push_back(static_cast<int>(cpus_in[(rank * threads + i) % cpus_in.size()]));
  if (!cpus.empty() && !amorph::pin_this_thread(cpus[0]))
    std::fprintf(stderr, "td3_vs_torch: warning: could not pin to CPU %d\n", cpus[0]);

  const int B = static_cast<int>(batch), L = static_cast<int>(limbs), S = 19, N = B * L;
  const Td3Config td3 = preset->td3;
  std::vector<int> parents;
  if (graph) {
    parents.assign(parents_in.begin(), parents_in.end());
    if (!amorph::is_preorder_tree(parents.data(), L))
      return args.usage_error("--parents is not a tree in pre-order (parents[0] -1 or -2, "
                              "0 <= parents[i] < i)");
    // The trainer takes SMP's max_children from its training bodies; here there is one.
    if (SmpConfig* smp = actor_config.as<SmpConfig>()) {
      std::vector<int> counts(parents.size());
      smp->max_children =
          std::max(1, amorph::most_children(smp->graph, parents.data(), L, counts.data()));
    }
  }
  Td3Learner learner(actor_config, td3, static_cast<uint64_t>(seed), B, L,
                     static_cast<int>(threads), cpus, Td3Parallel{world.get(), 1});
  std::mt19937_64 rng(static_cast<uint64_t>(seed) + 1);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<Batch> batches(4);
  for (Batch& b : batches) {
    for (auto [v, n] : {std::pair{&b.state, N * S}, std::pair{&b.next_state, N * S},
                        std::pair{&b.action, N}, std::pair{&b.reward, B}}) {
      v->resize(n);
      for (float& x : *v) x = g(rng);
    }
    for (float& a : b.action) a = std::max(-1.0f, std::min(1.0f, 0.5f * a));
    b.not_done.assign(B, 1.0f);
  }
  std::vector<float> noise(N);
  const Td3Config& config = learner.config();
  long long it = 0;
  Td3Timing phases;  // the pair's sums
  auto iteration = [&] {
    const Batch& b = batches[it % batches.size()];
    draw_smoothing_noise(noise.data(), N, config.policy_noise, config.noise_clip, rng);
    const Td3Timing t =
        learner
            .iteration(Td3Batch{b.state.data(), b.action.data(), b.reward.data(),
                                b.not_done.data(), b.next_state.data(), noise.data(), B, L,
                                parents.empty() ? nullptr : parents.data()},
                       it)
            .timing;
    phases.chunks += t.chunks;
    phases.exchange += t.exchange;
    phases.update += t.update;
    ++it;
  };
  for (long long i = 0; i < warmup + (warmup % 2); ++i) iteration();  // end on an even index
  const double capacity = parallel_capacity(static_cast<int>(threads), cpus);
  std::vector<double> per_iteration_ms, chunks_ms, exchange_ms, update_ms;
  const double cpu0 = cpu_ms();
  for (long long p = 0; p < pairs; ++p) {
    phases = Td3Timing{};
    const double t0 = now_ms();
    iteration();
    iteration();
    per_iteration_ms.push_back((now_ms() - t0) / 2);
    chunks_ms.push_back(phases.chunks * 1e3 / 2);
    exchange_ms.push_back(phases.exchange * 1e3 / 2);
    update_ms.push_back(phases.update * 1e3 / 2);
  }
  if (rank != 0) return 0;
  const double received_bytes =
      (learner.exchanged_bytes(1, true) + learner.exchanged_bytes(1, false)) / 2.0;
  const double cpu_per_iteration = (cpu_ms() - cpu0) / (2.0 * pairs);
  const auto stats = percentiles(per_iteration_ms);
  std::vector<double> sorted = per_iteration_ms;
  std::sort(sorted.begin(), sorted.end());
  const double p90 = sorted[std::min(sorted.size() - 1, sorted.size() * 9 / 10)];
  if (args.set("--json")) {
    Json j;
    j.begin_object()
        .field("impl", "amorph")
        .field("arch", arch)
        .field("threads", threads)
        .field("ranks", ranks)
        .field("chunks", learner.chunks())
        .field("batch", batch)
        .field("limbs", limbs)
        .field("pairs", pairs)
        .field("median_ms", stats.p50)
        .field("p90_ms", p90)
        .field("p99_ms", stats.p99)
        .field("max_ms", stats.max)
        .field("mean_ms", stats.mean)
        .field("cpu_ms", cpu_per_iteration)
        .field("parallel_capacity", capacity)
        .field("chunks_ms", percentiles(chunks_ms).p50)
        .field("exchange_ms", percentiles(exchange_ms).p50)
        .field("update_ms", percentiles(update_ms).p50)
        .field("received_bytes", received_bytes)
        .end_object();
    std::printf("%s\n", j.str().c_str());
  } else {
    std::printf("amorph TD3 iteration (%s), batch %d x %d limbs, %lld thread(s): median %.2f "
                "ms, p90 %.2f, p99 %.2f, max %.2f; CPU %.2f ms per iteration (%lld pairs after "
                "%lld warm-up); the machine gave %.2f cores' worth of time to %lld busy threads\n",
                arch.c_str(), B, L, threads, stats.p50, p90, stats.p99, stats.max,
                cpu_per_iteration, pairs, warmup, capacity, threads);
    if (world)
      std::printf("  %d ranks, %d chunks: chunks %.2f ms, exchange %.2f ms, update %.2f ms "
                  "(medians); each rank receives %.2f MiB per iteration\n",
                  ranks, learner.chunks(), percentiles(chunks_ms).p50,
                  percentiles(exchange_ms).p50, percentiles(update_ms).p50,
                  received_bytes / (1024.0 * 1024.0));
  }
  return 0;
}
