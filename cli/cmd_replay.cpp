// amorph replay --log FILE --policy P: a recorded LCM run (lcm-logger's log of robots and a policy
// node) run again through a policy, offline, and its actions compared with the recorded ones.
// The policy may come from standard input (--policy -); the log may not: it is read twice.
//
// What the node did, and what replay redoes: the node answers an observation (robot id,
// incarnation, sequence) with an action carrying the same three numbers, computed by one
// act_batch call over every robot waiting at that moment, with each robot's announced body graph.
// The robots of one call are published one after another and share compute_us and batch_robots,
// so replay finds each recorded call again (consecutive actions of one node id with the same
// compute_us and batch_robots, each robot once, up to batch_robots of them), looks up the
// observation each action answers and the announcement of its robot's run, and makes the same
// act_batch call in the same robot order. A call the log does not hold whole (the node published
// fewer actions than batch_robots: its act_batch failed and it acted robot by robot, as the
// node does then) is redone robot by robot. docs/lcm.md, "Record and replay", says it for users.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <deque>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "amorph/body_graph.h"
#include "amorph/node/messages.h"
#include "amorph/session.h"
#include "args.h"
#include "commands.h"
#include "json.h"
#include "node_text.h"
#include "lcm_log.h"
#include "stdio_paths.h"

namespace amorph::cli {
namespace {

using node::Drop;
using node::kDropReasons;

// Exit statuses beyond the CLI's 0 / 1 / 2.
constexpr int kExitDifferent = 1;     // compared, and some action differs by more than --tolerance
constexpr int kExitCannotCompare = 3;  // the log or the policy does not allow a comparison

// Observations kept per robot run while waiting for their answer; an older one that was never
// answered counts as unanswered. The node answers within milliseconds: this is seconds of steps.
constexpr size_t kPendingPerRun = 1024;
// Distinct channel names (other than ours) remembered for the hint when nothing matched.
constexpr size_t kOtherChannelsRemembered = 8;
// --tolerance's upper bound (ArgParser::range): far above any |difference| of actions that
// matters (they are about 1); only a typo lands beyond it.
constexpr double kMaxTolerance = 1e30;

// A typed failure: what is printed, and the stable kind in brackets.
struct Failure {
  std::string kind;
  std::string message;
};
int cannot_compare(const Failure& f) {
  std::fprintf(stderr, "amorph replay: %s [%s]\n", f.message.c_str(), f.kind.c_str());
  return kExitCannotCompare;
}

using RunKey = std::pair<int32_t, int64_t>;  // robot id, incarnation

// A robot run's body, from its announcement (the first accepted one in the log).
struct Body {
  std::string name;
  int32_t n_limbs = 0;
  int32_t features = 0;
  int64_t hash = 0;
  std::vector<int> parents;  // (n_limbs)
  bool answered = false;     // some recorded action answers this run
};

struct PendingObservation {
  int64_t sequence = 0;
  std::vector<float> tokens;  // (n_limbs x F)
  bool answered = false;
};

// One recorded action, with what it answers when that observation is in the log.
struct Member {
  int32_t robot_id = 0;
  RunKey run;
  bool matched = false;
  std::vector<float> recorded;  // (action n_limbs)
  std::vector<float> tokens;    // (n_limbs x F) the observation it answers
  const Body* body = nullptr;
};

// The recorded act_batch call being collected for one node id.
struct OpenCall {
  uint32_t compute_bits = 0;  // compute_us, as bits: shared by every action of one call
  int32_t batch_robots = 0;
  std::vector<Member> members;
};

struct RobotStats {
  std::string body;  // the first announced run's name
  int32_t limbs = 0;
  std::set<int64_t> incarnations;
  uint64_t observations = 0, compared = 0, identical = 0, beyond = 0, refused = 0,
           wrong_limbs = 0, unmatched_actions = 0, unanswered = 0;
  uint64_t values = 0, zero_values = 0;  // compared action values, and how many of them equal
  std::vector<float> nonzero;            // |difference| of every value that differs
  double max_abs = 0;
};

// Nearest-rank median of the |differences|: zero_values zeros and the nonzero ones.
double median_abs(uint64_t zero_values, std::vector<float> nonzero) {
  const uint64_t n = zero_values + nonzero.size();
  if (n == 0) return 0;
  const uint64_t rank = (n + 1) / 2;  // 1-based
  if (rank <= zero_values) return 0;
  std::sort(nonzero.begin(), nonzero.end());
  return nonzero[rank - zero_values - 1];
}

class Replay {
 public:
  Replay(const node::Channels& channels, double tolerance)
      : channels_(channels), tolerance_(tolerance) {
    node::reserve_action(&action_, node::kMaxAnnouncedLimbs);
  }

  // Pass 1: the announcements, which runs were answered, the largest call. False on a log error
  // (a truncated tail is tolerated with allow_truncated: what came before it is used).
  bool scan(const std::string& path, bool allow_truncated, Failure* failure);
  // Whether the policy can answer every answered run's body as the node did; else why not.
  bool check_policy(const std::shared_ptr<const Policy>& policy, Failure* failure);
  // Pass 2: observations and actions, in log order; every recorded call redone and compared.
  bool compare(const std::string& path, bool allow_truncated, Failure* failure);

  void print_text(const std::string& log, const std::string& policy) const;
  void print_json(const std::string& log, const std::string& policy) const;
  uint64_t total(uint64_t RobotStats::*field) const {
    uint64_t n = 0;
    for (const auto& [id, r] : robots_) n += r.*field;
    return n;
  }
  bool nothing_compared() const {
    return total(&RobotStats::compared) + total(&RobotStats::refused) +
               total(&RobotStats::wrong_limbs) == 0;
  }
  bool passed() const {
    return total(&RobotStats::beyond) + total(&RobotStats::refused) +
               total(&RobotStats::wrong_limbs) == 0;
  }
  std::string nothing_compared_message(const std::string& log) const;

 private:
  bool read_all(const std::string& path, bool allow_truncated, Failure* failure, bool first_pass);
  void on_announcement(const uint8_t* data, size_t size);
  void on_observation(const uint8_t* data, size_t size);
  void on_action(const uint8_t* data, size_t size);
  void flush(OpenCall* call);
  void compare_one(const Member& m, const float* replayed);
  RobotStats& robot(int32_t id);

  node::Channels channels_;
  double tolerance_;
  std::map<RunKey, Body> bodies_;
  std::set<RunKey> answered_runs_;
  int max_batch_ = 1;
  // Counts from the first pass (every event is seen by both).
  uint64_t events_ = 0, observations_ = 0, actions_ = 0, announcements_ = 0, other_events_ = 0;
  std::map<std::string, uint64_t> other_channels_;
  bool truncated_tail_ = false;
  std::string truncated_message_;
  uint64_t observation_drops_[kDropReasons] = {}, action_drops_[kDropReasons] = {},
           announcement_drops_[kDropReasons] = {};
  // The second pass.
  std::shared_ptr<const Policy> policy_;
  std::unique_ptr<Session> session_;
  int features_ = 0;
  std::map<RunKey, std::deque<PendingObservation>> pending_;
  std::map<int64_t, OpenCall> open_calls_;  // by node id
  std::set<int64_t> node_ids_;
  std::map<int32_t, RobotStats> robots_;
  std::map<std::string, uint64_t> refusals_;  // act() statuses of the replayed policy
  uint64_t calls_ = 0, partial_calls_ = 0;
  amorph_lcm::observation_t observation_{};
  amorph_lcm::action_t action_{};
  amorph_lcm::morphology_t morphology_{};
  std::vector<float> batch_tokens_, batch_actions_;
  std::vector<int> batch_parents_, batch_limbs_;
};

RobotStats& Replay::robot(int32_t id) {
  auto [it, inserted] = robots_.try_emplace(id);
  if (inserted) {
    // Named after the first announced run of this robot id.
    auto b = bodies_.lower_bound({id, INT64_MIN});
    if (b != bodies_.end() && b->first.first == id) {
      it->second.body = b->second.name;
      it->second.limbs = b->second.n_limbs;
    }
  }
  return it->second;
}

bool Replay::read_all(const std::string& path, bool allow_truncated, Failure* failure,
                      bool first_pass) {
  LcmLogReader reader;
  if (!reader.open(path)) {
    *failure = {to_string(reader.error()), reader.message()};
    return false;
  }
  LogEvent e;
  while (reader.next(&e)) {
    const bool obs = e.channel == channels_.observations;
    const bool act = e.channel == channels_.actions;
    const bool ann = e.channel == channels_.announcements;
    if (first_pass) {
      ++events_;
      if (obs) ++observations_;
      else if (act) ++actions_;
      else if (ann) ++announcements_;
      else {
        ++other_events_;
        const std::string name(e.channel);
        if (other_channels_.count(name) || other_channels_.size() < kOtherChannelsRemembered)
          ++other_channels_[name];
      }
      if (ann) on_announcement(e.data, e.size);
      if (act) {
        const Drop d = node::decode_action(e.data, e.size, node::kMaxAnnouncedLimbs, &action_);
        if (d == Drop::kNone) {
          answered_runs_.insert({action_.robot_id, action_.incarnation});
          max_batch_ = std::max(max_batch_, std::min(action_.batch_robots, 4096));
        }
      }
    } else {
      if (obs) on_observation(e.data, e.size);
      if (act) on_action(e.data, e.size);
    }
  }
  if (reader.error() == LogError::kNone) return true;
  if (reader.error() == LogError::kTruncated && allow_truncated) {
    truncated_tail_ = true;
    truncated_message_ = reader.message();
    return true;
  }
  *failure = {to_string(reader.error()),
              reader.message() +
                  (reader.error() == LogError::kTruncated
                       ? " (--allow-truncated compares the complete events before it)"
                       : "")};
  return false;
}

bool Replay::scan(const std::string& path, bool allow_truncated, Failure* failure) {
  if (!read_all(path, allow_truncated, failure, true)) return false;
  for (auto& [key, body] : bodies_) body.answered = answered_runs_.count(key) > 0;
  return true;
}

void Replay::on_announcement(const uint8_t* data, size_t size) {
  Drop d = node::decode_morphology(data, size, &morphology_);
  const amorph_lcm::morphology_t& m = morphology_;
  if (d == Drop::kNone) {
    auto it = bodies_.find({m.robot_id, m.incarnation});
    if (it == bodies_.end()) {
      Body b;
      b.name = m.name;
      b.n_limbs = m.n_limbs;
      b.features = m.features_per_limb;
      b.hash = m.morphology_hash;
      b.parents.assign(m.parents.begin(), m.parents.end());
      bodies_.emplace(RunKey{m.robot_id, m.incarnation}, std::move(b));
    } else if (it->second.hash != m.morphology_hash) {
      d = Drop::kMorphologyMismatch;  // one run, another body: the node refuses it too
    }
  }
  if (d != Drop::kNone) ++announcement_drops_[static_cast<int>(d)];
}

bool Replay::check_policy(const std::shared_ptr<const Policy>& policy, Failure* failure) {
  const NetworkConfig& c = policy->config();
  if (policy->metadata().role != "actor") {
    *failure = {"not_an_actor", "the policy's role is '" + policy->metadata().role +
                                    "', not 'actor': a policy node answers with actions, which "
                                    "only an actor gives"};
    return false;
  }
  if (c.outputs_per_token != 1) {
    *failure = {"not_an_actor", "the policy has " + std::to_string(c.outputs_per_token) +
                                    " outputs per limb; a policy node answers with one action "
                                    "per limb"};
    return false;
  }
  const GraphKind graph = c.graph() ? *c.graph() : GraphKind::kMorphology;
  std::vector<std::string> problems;
  size_t unsupported = 0;
  int max_limbs = 1, runs = 0;
  std::vector<int> counts;
  for (const auto& [key, body] : bodies_) {
    if (!body.answered) continue;
    ++runs;
    max_limbs = std::max(max_limbs, body.n_limbs);
    std::string why;
    if (body.features != c.features_per_token) {
      why = "its tokens have " + std::to_string(body.features) +
            " features per limb, the policy reads " + std::to_string(c.features_per_token);
    } else if (c.max_children() > 0) {
      counts.assign(static_cast<size_t>(body.n_limbs), 0);
      const int most = most_children(graph, body.parents.data(), body.n_limbs, counts.data());
      if (most > c.max_children())
        why = "on the policy's " + std::string(to_string(graph)) + " graph a limb has " +
              std::to_string(most) + " children, the policy has " +
              std::to_string(c.max_children()) + " message slots";
    }
    if (why.empty()) continue;
    if (++unsupported <= 4)
      problems.push_back(body.name + " (robot " + std::to_string(key.first) + ", " +
                         std::to_string(body.n_limbs) + " limbs): " + why);
  }
  if (unsupported > 0) {
    std::string message = "the policy cannot run " + std::to_string(unsupported) + " of the " +
                          std::to_string(runs) + " answered robot runs in the log: ";
    for (size_t i = 0; i < problems.size(); ++i) message += (i ? "; " : "") + problems[i];
    if (unsupported > problems.size()) message += "; ...";
    *failure = {"unsupported_body", message};
    return false;
  }
  // As many robots per call as the largest recorded call, but no more than there are runs.
  const int max_robots = std::max(1, std::min(max_batch_, std::max(runs, 1)));
  SessionResult s = Session::create(policy, max_limbs, max_robots);
  if (!s.ok()) {
    *failure = {"session", "cannot run the policy for " + std::to_string(max_robots) +
                               " robots of up to " + std::to_string(max_limbs) +
                               " limbs: " + s.message};
    return false;
  }
  policy_ = policy;
  session_ = std::move(s.session);
  features_ = c.features_per_token;
  batch_tokens_.resize(static_cast<size_t>(max_robots) * max_limbs * features_);
  batch_actions_.resize(static_cast<size_t>(max_robots) * max_limbs);
  batch_parents_.resize(static_cast<size_t>(max_robots) * max_limbs);
  batch_limbs_.resize(static_cast<size_t>(max_robots));
  node::reserve_observation(&observation_, node::kMaxAnnouncedLimbs * features_);
  return true;
}

bool Replay::compare(const std::string& path, bool allow_truncated, Failure* failure) {
  if (!read_all(path, allow_truncated, failure, false)) return false;
  for (auto& [id, call] : open_calls_) flush(&call);
  for (auto& [key, queue] : pending_)
    for (const PendingObservation& p : queue)
      if (!p.answered) ++robot(key.first).unanswered;
  return true;
}

void Replay::on_observation(const uint8_t* data, size_t size) {
  const node::ObservationLimits limits{features_, node::kMaxAnnouncedLimbs, 0,
                                       GraphKind::kMorphology};
  Drop d = node::decode_observation(data, size, limits, &observation_);
  const amorph_lcm::observation_t& o = observation_;
  auto body = bodies_.end();
  if (d == Drop::kNone) {
    body = bodies_.find({o.robot_id, o.incarnation});
    if (body == bodies_.end())
      d = Drop::kUnannounced;
    else if (body->second.hash != o.morphology_hash || body->second.n_limbs != o.n_limbs)
      d = Drop::kMorphologyMismatch;
  }
  if (d != Drop::kNone) {
    ++observation_drops_[static_cast<int>(d)];
    return;
  }
  RobotStats& r = robot(o.robot_id);
  ++r.observations;
  r.incarnations.insert(o.incarnation);
  std::deque<PendingObservation>& queue = pending_[{o.robot_id, o.incarnation}];
  if (queue.size() >= kPendingPerRun) {
    if (!queue.front().answered) ++r.unanswered;
    queue.pop_front();
  }
  queue.push_back({o.sequence, o.tokens, false});
}

void Replay::on_action(const uint8_t* data, size_t size) {
  const Drop d = node::decode_action(data, size, node::kMaxAnnouncedLimbs, &action_);
  if (d != Drop::kNone) {
    ++action_drops_[static_cast<int>(d)];
    return;
  }
  const amorph_lcm::action_t& a = action_;
  if (node_ids_.size() < 16) node_ids_.insert(a.node_id);
  Member m;
  m.robot_id = a.robot_id;
  m.run = {a.robot_id, a.incarnation};
  m.recorded = a.actions;
  auto queue = pending_.find(m.run);
  if (queue != pending_.end()) {
    for (auto p = queue->second.rbegin(); p != queue->second.rend(); ++p) {
      if (p->sequence != a.sequence) continue;
      p->answered = true;
      m.matched = true;
      m.tokens = p->tokens;
      m.body = &bodies_.at(m.run);
      break;
    }
  }
  if (!m.matched) ++robot(a.robot_id).unmatched_actions;

  uint32_t bits = 0;
  std::memcpy(&bits, &a.compute_us, sizeof bits);
  OpenCall& call = open_calls_[a.node_id];
  bool same_call = !call.members.empty() && call.compute_bits == bits &&
                   call.batch_robots == a.batch_robots &&
                   static_cast<int32_t>(call.members.size()) < call.batch_robots;
  for (const Member& other : call.members)
    if (other.robot_id == a.robot_id) same_call = false;  // a robot is in one call once
  if (!same_call) {
    flush(&call);
    call.compute_bits = bits;
    call.batch_robots = a.batch_robots;
  }
  call.members.push_back(std::move(m));
  if (static_cast<int32_t>(call.members.size()) >= call.batch_robots) flush(&call);
}

void Replay::compare_one(const Member& m, const float* replayed) {
  RobotStats& r = robot(m.robot_id);
  const int n = m.body->n_limbs;
  if (static_cast<int>(m.recorded.size()) != n) {
    ++r.wrong_limbs;
    return;
  }
  ++r.compared;
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    const double diff = std::fabs(static_cast<double>(m.recorded[i]) - replayed[i]);
    ++r.values;
    if (diff == 0) ++r.zero_values;
    else r.nonzero.push_back(static_cast<float>(diff));
    worst = std::max(worst, diff);
  }
  r.max_abs = std::max(r.max_abs, worst);
  if (worst == 0) ++r.identical;
  if (worst > tolerance_) ++r.beyond;
}

void Replay::flush(OpenCall* call) {
  if (call->members.empty()) return;
  std::vector<const Member*> matched;
  for (const Member& m : call->members)
    if (m.matched) matched.push_back(&m);
  const bool whole = static_cast<int32_t>(call->members.size()) == call->batch_robots &&
                     matched.size() == call->members.size() &&
                     matched.size() <= batch_limbs_.size();
  ++calls_;
  if (!whole) ++partial_calls_;
  bool done = false;
  if (whole) {
    // The recorded call, robot for robot: one act_batch as the node made it.
    size_t at = 0;
    for (size_t r = 0; r < matched.size(); ++r) {
      const Member& m = *matched[r];
      const size_t n = static_cast<size_t>(m.body->n_limbs);
      std::memcpy(batch_tokens_.data() + at * features_, m.tokens.data(),
                  n * features_ * sizeof(float));
      std::memcpy(batch_parents_.data() + at, m.body->parents.data(), n * sizeof(int));
      batch_limbs_[r] = m.body->n_limbs;
      at += n;
    }
    if (session_->act_batch(batch_tokens_.data(), batch_parents_.data(), batch_limbs_.data(),
                            static_cast<int>(matched.size()), batch_actions_.data()) ==
        ActStatus::kOk) {
      at = 0;
      for (const Member* m : matched) {
        compare_one(*m, batch_actions_.data() + at);
        at += static_cast<size_t>(m->body->n_limbs);
      }
      done = true;
    }
  }
  if (!done) {
    // One robot at a time: a call the log holds only in part, or one whose act_batch failed
    // (the node then acts robot by robot too).
    for (const Member* m : matched) {
      const ActStatus st = session_->act(m->tokens.data(), m->body->parents.data(),
                                         m->body->n_limbs, batch_actions_.data());
      if (st == ActStatus::kOk) {
        compare_one(*m, batch_actions_.data());
      } else {
        ++robot(m->robot_id).refused;
        ++refusals_[to_string(st)];
      }
    }
  }
  call->members.clear();
}

std::string Replay::nothing_compared_message(const std::string& log) const {
  std::string s = "nothing to compare: " + log + " holds " + std::to_string(events_) +
                  " events, " + std::to_string(observations_) + " on " + channels_.observations +
                  ", " + std::to_string(actions_) + " on " + channels_.actions + ", " +
                  std::to_string(announcements_) + " on " + channels_.announcements;
  if (actions_ == 0) s += "; no recorded action to compare with";
  else s += "; no recorded action answers an observation of an announced robot in the log";
  if (!other_channels_.empty()) {
    s += " (other channels:";
    for (const auto& [name, n] : other_channels_) s += " " + name + " " + std::to_string(n);
    s += "; another --channel-prefix?)";
  }
  return s;
}

void Replay::print_text(const std::string& log, const std::string& policy) const {
  std::printf("amorph replay: %s against %s (%s kernels; channels %s, %s, %s; tolerance %g)\n",
              log.c_str(), policy.c_str(), policy_->kernel_name(), channels_.observations.c_str(),
              channels_.actions.c_str(), channels_.announcements.c_str(), tolerance_);
  std::printf("log: %llu events: %llu observations, %llu actions, %llu announcements, %llu on other "
              "channels\n",
              static_cast<unsigned long long>(events_),
              static_cast<unsigned long long>(observations_),
              static_cast<unsigned long long>(actions_),
              static_cast<unsigned long long>(announcements_),
              static_cast<unsigned long long>(other_events_));
  if (truncated_tail_) std::printf("log: %s (left out)\n", truncated_message_.c_str());
  std::printf("%-8s %-24s %5s %9s %9s %9s %12s %12s %10s %9s\n", "robot", "body", "limbs",
              "compared", "identical", "beyond", "max |diff|", "median", "unanswered", "unmatched");
  RobotStats all;
  for (const auto& [id, r] : robots_) {
    std::printf("%-8d %-24s %5d %9llu %9llu %9llu %12.6g %12.6g %10llu %9llu\n", id,
                r.body.empty() ? "(unannounced)" : r.body.c_str(), r.limbs,
                static_cast<unsigned long long>(r.compared),
                static_cast<unsigned long long>(r.identical),
                static_cast<unsigned long long>(r.beyond), r.max_abs,
                median_abs(r.zero_values, r.nonzero),
                static_cast<unsigned long long>(r.unanswered),
                static_cast<unsigned long long>(r.unmatched_actions));
    all.compared += r.compared;
    all.identical += r.identical;
    all.beyond += r.beyond;
    all.unanswered += r.unanswered;
    all.unmatched_actions += r.unmatched_actions;
    all.zero_values += r.zero_values;
    all.nonzero.insert(all.nonzero.end(), r.nonzero.begin(), r.nonzero.end());
    all.max_abs = std::max(all.max_abs, r.max_abs);
  }
  std::printf("%-8s %-24s %5s %9llu %9llu %9llu %12.6g %12.6g %10llu %9llu\n", "all", "", "",
              static_cast<unsigned long long>(all.compared),
              static_cast<unsigned long long>(all.identical),
              static_cast<unsigned long long>(all.beyond), all.max_abs,
              median_abs(all.zero_values, all.nonzero),
              static_cast<unsigned long long>(all.unanswered),
              static_cast<unsigned long long>(all.unmatched_actions));
  std::string nodes;
  for (int64_t id : node_ids_) nodes += (nodes.empty() ? "" : ", ") + node_id_text(id);
  std::printf("calls: %llu recorded act_batch calls redone (%llu robot by robot: held in part); "
              "node%s %s\n",
              static_cast<unsigned long long>(calls_),
              static_cast<unsigned long long>(partial_calls_), node_ids_.size() == 1 ? "" : "s",
              nodes.empty() ? "none" : nodes.c_str());
  std::printf("refused messages: observations %s | actions %s | announcements %s\n",
              drops_text(observation_drops_).c_str(), drops_text(action_drops_).c_str(),
              drops_text(announcement_drops_).c_str());
  const uint64_t refused = total(&RobotStats::refused), wrong = total(&RobotStats::wrong_limbs);
  if (refused) {
    std::string why;
    for (const auto& [name, n] : refusals_)
      why += (why.empty() ? "" : ", ") + name + " " + std::to_string(n);
    std::printf("the policy refused %llu recorded observations (%s)\n",
                static_cast<unsigned long long>(refused), why.c_str());
  }
  if (wrong)
    std::printf("%llu recorded actions have another limb count than their observation\n",
                static_cast<unsigned long long>(wrong));
  if (passed())
    std::printf("result: %s: %llu of %llu compared actions %s\n",
                all.identical == all.compared ? "identical" : "within tolerance",
                static_cast<unsigned long long>(all.compared - all.beyond),
                static_cast<unsigned long long>(all.compared),
                all.identical == all.compared ? "equal the recorded ones bit for bit"
                                              : "within the tolerance of the recorded ones");
  else
    std::printf("result: DIFFERENT: %llu of %llu compared actions differ by more than %g "
                "(max |diff| %.6g)%s\n",
                static_cast<unsigned long long>(all.beyond),
                static_cast<unsigned long long>(all.compared), tolerance_, all.max_abs,
                refused + wrong ? ", and some could not be compared (above)" : "");
}

void Replay::print_json(const std::string& log, const std::string& policy) const {
  Json j;
  j.begin_object();
  j.field("log", log).field("policy", policy).field("kernels", policy_->kernel_name());
  j.field("tolerance", tolerance_);
  j.key("channels").begin_object();
  j.field("observations", channels_.observations).field("actions", channels_.actions);
  j.field("announcements", channels_.announcements).end_object();
  j.key("events").begin_object();
  j.field("total", events_).field("observations", observations_).field("actions", actions_);
  j.field("announcements", announcements_).field("other_channels", other_events_).end_object();
  j.field("truncated_tail", truncated_tail_);
  uint64_t zeros = 0;
  std::vector<float> nonzero;
  double max_abs = 0;
  j.key("robots").begin_array();
  for (const auto& [id, r] : robots_) {
    j.begin_object();
    j.field("robot_id", id).field("body", r.body).field("limbs", r.limbs);
    j.field("incarnations", static_cast<unsigned long long>(r.incarnations.size()));
    j.field("observations", r.observations).field("compared", r.compared);
    j.field("identical", r.identical).field("beyond_tolerance", r.beyond);
    j.field("max_abs_diff", r.max_abs).field("median_abs_diff", median_abs(r.zero_values, r.nonzero));
    j.field("refused", r.refused).field("wrong_limbs", r.wrong_limbs);
    j.field("unanswered_observations", r.unanswered);
    j.field("unmatched_actions", r.unmatched_actions);
    j.end_object();
    zeros += r.zero_values;
    nonzero.insert(nonzero.end(), r.nonzero.begin(), r.nonzero.end());
    max_abs = std::max(max_abs, r.max_abs);
  }
  j.end_array();
  j.field("compared", total(&RobotStats::compared));
  j.field("identical", total(&RobotStats::identical));
  j.field("beyond_tolerance", total(&RobotStats::beyond));
  j.field("max_abs_diff", max_abs).field("median_abs_diff", median_abs(zeros, nonzero));
  j.field("refused", total(&RobotStats::refused));
  j.field("wrong_limbs", total(&RobotStats::wrong_limbs));
  j.field("unanswered_observations", total(&RobotStats::unanswered));
  j.field("unmatched_actions", total(&RobotStats::unmatched_actions));
  j.field("calls", calls_).field("partial_calls", partial_calls_);
  j.key("node_ids").begin_array();
  for (int64_t id : node_ids_) j.value(node_id_text(id));
  j.end_array();
  j.key("dropped").begin_object();
  j.key("observations");
  drops_json(j, observation_drops_);
  j.key("actions");
  drops_json(j, action_drops_);
  j.key("announcements");
  drops_json(j, announcement_drops_);
  j.end_object();
  j.field("pass", passed());
  j.end_object();
  std::printf("%s\n", j.str().c_str());
}

}  // namespace

int run_replay(int argc, char** argv) {
  ArgParser args(
      "amorph replay",
      "Run a recorded LCM run (an lcm-logger log of robots and a policy node) through a policy\n"
      "and compare its actions with the recorded ones: how many were compared, how many are\n"
      "identical, the largest and the median absolute difference, per robot.",
      "Each recorded action is matched to the observation it answers (robot id, incarnation and\n"
      "sequence) and to its robot's announced body; the node's act_batch calls are found again\n"
      "(the actions of one call share compute_us and batch_robots) and redone as the node made\n"
      "them. Every action value is compared, the torso's too: a value passes when |recorded -\n"
      "replayed| <= --tolerance, so the default 0 asks for identical actions. Observations the\n"
      "recording never answered (superseded, refused, missed) and actions whose observation is\n"
      "not in the log are counted (unanswered, unmatched), not compared. Kernels other than the\n"
      "recording node's (AMORPH_KERNELS; the first line of the output names them) differ by\n"
      "float rounding, about 1e-5.\n"
      "Exit status: 0 every compared action within the tolerance; 1 some action beyond it, or\n"
      "the policy refused an observation the recording answered; 2 usage error; 3 nothing could\n"
      "be compared: the log is unreadable, truncated or corrupt, the policy is not an actor or\n"
      "cannot run a logged body, or no recorded action answers a logged observation (the error\n"
      "line ends in its kind: [log_truncated], [unsupported_body], [nothing_to_compare], ...).\n"
      "Record with lcm-logger, replay into a node with lcm-logplayer: docs/lcm.md, Record and\n"
      "replay.");
  args.option("--log", "FILE", "an LCM log file (lcm-logger's format; a file: it is read twice)",
              "", true);
  args.option("--policy", "FILE|-",
              "the policy to run on the recorded observations ('-': standard input)", "", true);
  args.option("--channel-prefix", "P", "the recording's channel prefix (as serve/sim --channel-prefix)",
              "");
  args.option("--tolerance", "T", "largest |difference| of an action value that still passes", "0");
  args.flag("--allow-truncated", "compare what comes before a truncated last event (a killed logger)");
  args.flag("--json", "the result as one JSON object on stdout");
  args.range("--tolerance", 0, kMaxTolerance);
  if (!args.parse(argc, argv)) return args.exit_code();
  const double tolerance = args.number("--tolerance");
  if (args.failed()) return 2;
  const std::string prefix = args.str("--channel-prefix");
  if (const std::string why = node::Channels::check_prefix(prefix); !why.empty())
    return args.usage_error("--channel-prefix: " + why);
  const std::string log = args.str("--log"), policy_path = args.str("--policy");
  if (is_stdio(log))
    return args.usage_error("--log must be a file: replay reads it twice (only --policy may be "
                            "'-')");
  const bool allow_truncated = args.set("--allow-truncated");

  LoadResult loaded = load_policy_path(policy_path);
  if (!loaded.ok())
    return cannot_compare({to_string(loaded.error), "policy " + loaded.message});
  Replay replay(node::Channels::with_prefix(prefix), tolerance);
  Failure failure;
  if (!replay.scan(log, allow_truncated, &failure)) return cannot_compare(failure);
  if (!replay.check_policy(loaded.policy, &failure)) return cannot_compare(failure);
  if (!replay.compare(log, allow_truncated, &failure)) return cannot_compare(failure);
  if (replay.nothing_compared())
    return cannot_compare({"nothing_to_compare", replay.nothing_compared_message(log)});
  if (args.set("--json")) replay.print_json(log, policy_path);
  else replay.print_text(log, input_name(policy_path));
  return replay.passed() ? 0 : kExitDifferent;
}

}  // namespace amorph::cli
