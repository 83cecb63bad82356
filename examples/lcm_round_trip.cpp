// One LCM round trip, as a robot's controller does it: announce the robot's body (morphology_t),
// publish an observation_t of its limb tokens, wait for the action_t that answers it, print the
// actions. Needs a running policy node (`amorph serve`); of amorph it uses only the message types
// (schemas/*.lcm) and amorph/node/messages.h (channel names, morphology_hash, new_run_id, and
// encode_message, which would also sign with a key: see docs/lcm.md).
//
// LCM traffic must stay on this host: run both inside a private network namespace, e.g.
//   unshare -n sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo &&
//     build/cli/amorph serve --policy build/demo/reference_actor.amorph & pid=$!; sleep 1;
//     build/examples/lcm_round_trip; kill $pid'
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <cstdio>
#include <random>

#include "amorph/node/messages.h"  // channel names, the default URL (udpm with ttl=0)
#include "amorph_lcm/action_t.hpp"
#include "amorph_lcm/morphology_t.hpp"
#include "amorph_lcm/observation_t.hpp"

namespace {

struct Answer {
  bool received = false;
  amorph_lcm::action_t action;
  int64_t incarnation = 0, expected_sequence = 0;
  void on_action(const lcm::ReceiveBuffer*, const std::string&, const amorph_lcm::action_t* a) {
    if (a->robot_id == 1 && a->incarnation == incarnation && a->sequence == expected_sequence) {
      action = *a;
      received = true;
    }
  }
};

}  // namespace

int main() {
  lcm::LCM lcm(amorph::node::kDefaultLcmUrl);
  if (!lcm.good()) {
    std::fprintf(stderr, "LCM did not start on %s (is there a multicast route? see the header)\n",
                 amorph::node::kDefaultLcmUrl);
    return 1;
  }
  Answer answer;
  lcm.subscribe(amorph::node::kActionChannel, &Answer::on_action, &answer);

  // A 7-limb walker with 19 features per limb (the SMP token layout). The node serves only robots
  // that announced their body, under the incarnation (this run of the robot) they announced.
  amorph_lcm::morphology_t body{};
  body.robot_id = 1;
  body.features_per_limb = 19;
  body.incarnation = amorph::node::new_run_id();
  body.name = "walker_7_main";
  body.limb_names = {"torso", "thigh", "leg", "foot", "thigh_left", "leg_left", "foot_left"};
  body.parents = {-1, 0, 1, 2, 0, 4, 5};
  body.n_limbs = static_cast<int32_t>(body.limb_names.size());
  body.morphology_hash =
      amorph::node::morphology_hash(body.limb_names, body.parents, body.features_per_limb);
  lcm.publish(amorph::node::kMorphologyChannel, &body);

  // Real robots fill tokens from their state (docs/reference.md §3.1); here they are random.
  amorph_lcm::observation_t obs{};
  obs.n_limbs = body.n_limbs;
  obs.features_per_limb = body.features_per_limb;
  obs.n_tokens = obs.n_limbs * obs.features_per_limb;
  obs.robot_id = body.robot_id;
  obs.incarnation = body.incarnation;
  obs.sequence = 0;  // +1 every control step
  obs.utime = 0;
  obs.morphology_hash = body.morphology_hash;
  std::mt19937 rng(1);
  std::normal_distribution<float> g(0.0f, 1.0f);
  for (int i = 0; i < obs.n_tokens; ++i) obs.tokens.push_back(g(rng));
  answer.incarnation = obs.incarnation;
  answer.expected_sequence = obs.sequence;

  const auto start = std::chrono::steady_clock::now();
  lcm.publish(amorph::node::kObservationChannel, &obs);
  while (!answer.received) {
    if (std::chrono::steady_clock::now() - start > std::chrono::seconds(2)) {
      std::fprintf(stderr, "no answer within 2 s: is `amorph serve` running in this namespace?\n");
      return 1;
    }
    lcm.handleTimeout(100);
  }
  const double rtt_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
  std::printf("answered in %.0f us (policy compute %.1f us, %d robot(s) in its batch)\n", rtt_us,
              answer.action.compute_us, answer.action.batch_robots);
  for (int i = 0; i < answer.action.n_limbs; ++i)
    std::printf("limb %d: %+.6f%s\n", i, answer.action.actions[i], i == 0 ? "  (torso: ignored)" : "");
  return 0;
}
