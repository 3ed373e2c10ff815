#pragma once
/// @file
/// @brief Moving objects from 6D vectors (paper Section 7.2): vectors close in position and in
/// the direction of their velocity are clustered into objects (five vectors suffice; static
/// vectors and scattered noise make no phantom objects), objects keep their identity from frame
/// to frame through the ego-motion, and each gets a time to collision with the ego vehicle's
/// predicted path.
///
/// Per frame (ObjectTracker::update):
/// 1. Moving vectors: speed s = |v| >= min_speed and s / sigma_s >= min_speed_sigmas, where
///    sigma_s^2 = v^T C_v v / s^2 is the variance of the speed along v.
/// 2. Linkage: two moving vectors are neighbours when |p_i - p_j| <= max_distance (3D) and the
///    angle between v_i and v_j is <= max_angle_deg. Candidates come from a grid over x-z with
///    cells of max_distance (sorted cell keys, no hashing), so the cost is linear in the number
///    of vectors for bounded density. Clusters are the connected components (union-find, each
///    component represented by its smallest input index); those with >= min_vectors members
///    whose highest member reaches min_top_height (y) are objects, ordered by their smallest
///    member index.
/// 3. State of a cluster: position = sum w_i p_i / sum w_i with w_i = 1 / trace(C_p,i),
///    covariance = (sum w_i C_p,i / sum w_i) / n + S_p, with S_p the weighted spread
///    sum w_i (p_i - p)(p_i - p)^T / sum w_i (the object's extent); the velocity likewise with
///    w_i = 1 / trace(C_v,i).
/// 4. Identity: last frame's objects are predicted, p' = T_curr_prev (p + v dt), v' = R v, and
///    matched to the clusters greedily by increasing distance |p_cluster - p'| below match_gate
///    (ties by cluster, then object order). A matched cluster keeps the object's id; a new one
///    takes the next id (ids increase, starting at 1). An unmatched object survives up to
///    max_missed frames with its predicted state (`vectors` = 0, `missed` > 0).
/// 5. Collision: the ego vehicle drives its arc e(t) = v t ((1 - cos wt)/(wt), 0, sin(wt)/(wt))
///    (speed v along +z, yaw rate w about +y, in the vehicle frame of now), the object the line
///    o(t) = p + v_obj t. Both are sampled every kCollisionStep seconds over [0, horizon] and
///    d(t) = |o(t) - e(t)| is taken in the road plane (x, z). closest_approach = min d over the
///    samples, closest_time the first sample time where it is reached. time_to_collision is
///    the first time d(t) <= half_width, linearly interpolated between the two samples that
///    bracket the crossing (0 when d(0) <= half_width, +inf when d stays above half_width over
///    the horizon). The object is its cluster's mean position, a point: its own size is not
///    subtracted.
///
/// Threading: an ObjectTracker is not to be shared between threads that call update() at the
/// same time. update() runs on the calling thread; its result does not depend on f6d's thread
/// count. Memory: the workspaces are members; after reserve(n) (or once a frame of that size
/// has been seen) update() does not allocate, given an `out` vector reused across frames.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/core/error.hpp"

namespace f6d::objects {

/// One 6D vector: a tracked feature's filtered position and velocity.
struct ObjectVector {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();  ///< vehicle frame (m)
  Eigen::Vector3f velocity = Eigen::Vector3f::Zero();  ///< over ground, vehicle axes (m/s)
  Eigen::Matrix3f position_cov = Eigen::Matrix3f::Identity();
  Eigen::Matrix3f velocity_cov = Eigen::Matrix3f::Identity();
  std::uint32_t feature_id = 0;
};

/// Parameters of ObjectTracker.
struct ClusterParams {
  int min_vectors = 5;           ///< members of an object
  float max_distance = 1.5f;     ///< m, linkage distance of two positions
  float max_angle_deg = 25.f;    ///< linkage angle of two velocity directions
  float min_speed = 1.0f;        ///< m/s, slower vectors are static
  float min_speed_sigmas = 3.f;  ///< speed / its standard deviation to count as moving
  int max_missed = 3;            ///< frames an object survives unseen
  float match_gate = 2.5f;       ///< m, predicted object to cluster distance for identity
  float prediction_time = 0.5f;  ///< s, horizon of TrackedObject::predicted
  /// @brief m (position y, up): a cluster whose highest member stays below this is no object
  /// (a patch of road surface mismatched into the air is flat; a car, a cyclist or a pedestrian
  /// reaches up). Default: no such rule.
  float min_top_height = -std::numeric_limits<float>::infinity();

  void validate() const {
    require(min_vectors >= 2, "ClusterParams::min_vectors must be >= 2 (is ", min_vectors, ")");
    require(std::isfinite(max_distance) && max_distance > 0,
            "ClusterParams::max_distance must be positive and finite (is ", max_distance, ")");
    require(std::isfinite(max_angle_deg) && max_angle_deg >= 0 && max_angle_deg <= 180,
            "ClusterParams::max_angle_deg must be in [0, 180] (is ", max_angle_deg, ")");
    require(std::isfinite(min_speed) && min_speed > 0,
            "ClusterParams::min_speed must be positive and finite (is ", min_speed, ")");
    require(std::isfinite(min_speed_sigmas) && min_speed_sigmas >= 0,
            "ClusterParams::min_speed_sigmas must be finite and >= 0 (is ", min_speed_sigmas, ")");
    require(max_missed >= 0, "ClusterParams::max_missed must be >= 0 (is ", max_missed, ")");
    require(std::isfinite(match_gate) && match_gate > 0,
            "ClusterParams::match_gate must be positive and finite (is ", match_gate, ")");
    require(std::isfinite(prediction_time) && prediction_time >= 0,
            "ClusterParams::prediction_time must be finite and >= 0 (is ", prediction_time, ")");
    require(!std::isnan(min_top_height) && min_top_height < std::numeric_limits<float>::infinity(),
            "ClusterParams::min_top_height must be a number below +inf (is ", min_top_height, ")");
  }
};

/// The ego vehicle's predicted path: a circular arc in the road plane.
struct EgoPath {
  float speed = 0;          ///< m/s along +z
  float yaw_rate = 0;       ///< rad/s about +y (positive turns left)
  float half_width = 1.0f;  ///< m, collision radius around the vehicle origin
  float horizon = 3.0f;     ///< s
};

/// A moving object.
struct TrackedObject {
  std::uint32_t id = 0;  ///< stable over frames while the object is matched
  int vectors = 0;       ///< members this frame (0 while coasting unseen)
  int age = 0;           ///< frames since first seen
  int missed = 0;        ///< consecutive frames unseen
  Eigen::Vector3f position = Eigen::Vector3f::Zero();  ///< vehicle frame of now (m)
  Eigen::Vector3f velocity = Eigen::Vector3f::Zero();  ///< over ground (m/s)
  Eigen::Matrix3f position_cov = Eigen::Matrix3f::Zero();
  Eigen::Matrix3f velocity_cov = Eigen::Matrix3f::Zero();
  Eigen::Vector3f predicted = Eigen::Vector3f::Zero();  ///< position + velocity prediction_time
  float time_to_collision = std::numeric_limits<float>::infinity();  ///< s (file comment)
  float closest_approach = std::numeric_limits<float>::infinity();   ///< m (file comment)
  float closest_time = 0;                                            ///< s
  /// Extent of the member positions: (x_min, x_max, z_min, z_max); kept while coasting.
  Eigen::Vector4f bounds = Eigen::Vector4f::Zero();
};

/// Time step of the collision sampling (s).
inline constexpr float kCollisionStep = 0.01f;

/// @brief Time to collision and closest approach of an object (position p, velocity v) with
/// the ego vehicle's predicted arc, as defined in the file comment.
inline void collisionCheck(const Eigen::Vector3f& p, const Eigen::Vector3f& v, const EgoPath& ego,
                           float& time_to_collision, float& closest_approach, float& closest_time) {
  const int steps = std::max(0, static_cast<int>(std::ceil(ego.horizon / kCollisionStep - 1e-4f)));
  const double hw = ego.half_width;
  time_to_collision = std::numeric_limits<float>::infinity();
  closest_approach = std::numeric_limits<float>::infinity();
  closest_time = 0;
  double d_prev = 0, t_prev = 0;
  for (int k = 0; k <= steps; ++k) {
    const double t = std::min(double(k) * kCollisionStep, double(ego.horizon));
    const double a = double(ego.yaw_rate) * t;
    double f1, f2;  // (1 - cos a)/a, sin a / a
    if (std::abs(a) < 1e-4) {
      f1 = a / 2;
      f2 = 1 - a * a / 6;
    } else {
      f1 = (1 - std::cos(a)) / a;
      f2 = std::sin(a) / a;
    }
    const double ex = double(ego.speed) * t * f1, ez = double(ego.speed) * t * f2;
    const double dx = double(p.x()) + double(v.x()) * t - ex;
    const double dz = double(p.z()) + double(v.z()) * t - ez;
    const double d = std::sqrt(dx * dx + dz * dz);
    if (d < closest_approach) {
      closest_approach = static_cast<float>(d);
      closest_time = static_cast<float>(t);
    }
    if (!std::isfinite(time_to_collision) && d <= hw) {
      time_to_collision =
          k == 0 ? 0.f : static_cast<float>(t_prev + (d_prev - hw) / (d_prev - d) * (t - t_prev));
    }
    d_prev = d;
    t_prev = t;
  }
}

/// @brief Clusters moving 6D vectors into objects and tracks them over frames (file comment).
class ObjectTracker {
 public:
  /// Value of vectorObjectIds() for vectors in no object.
  static constexpr std::uint32_t kNoObject = 0;

  explicit ObjectTracker(const ClusterParams& p = {}) : p_(p) { p_.validate(); }

  const ClusterParams& params() const noexcept { return p_; }

  /// Sizes the workspaces for n vectors per frame.
  void reserve(int n) {
    require(n >= 0, "ObjectTracker::reserve: n must be >= 0 (is ", n, ")");
    const auto s = static_cast<std::size_t>(n);
    moving_.reserve(s);
    dir_.reserve(s);
    cells_.reserve(s);
    sorted_.reserve(s);
    parent_.reserve(s);
    label_.reserve(s);
    top_.reserve(s);
    ids_.reserve(s);
    acc_.reserve(s / static_cast<std::size_t>(p_.min_vectors) + 1);
    pairs_.reserve(256);
    prev_.reserve(64);
    next_.reserve(64);
    match_c_.reserve(64);
    match_o_.reserve(64);
    cluster_id_.reserve(64);
  }

  /// Forgets every object; ids start again at 1.
  void reset() {
    prev_.clear();
    next_id_ = 1;
  }

  /// @brief Objects of frame k.
  /// @param v            the 6D vectors of frame k (vehicle frame of frame k)
  /// @param n            their number
  /// @param T_curr_prev  ego-motion from frame k-1 to frame k (moves last frame's objects)
  /// @param dt           time since frame k-1 (s)
  /// @param ego          the ego vehicle's path for the collision check
  /// @param out          the objects (matched or new this frame, then coasting ones), by id
  /// Throws InvalidArgument for n < 0, a null array, non-finite vectors (naming the vector),
  /// dt <= 0, a non-finite T_curr_prev or ego path, a negative half width or horizon.
  void update(const ObjectVector* v, int n, const Eigen::Isometry3f& T_curr_prev, float dt,
              const EgoPath& ego, std::vector<TrackedObject>& out) {
    require(n >= 0, "ObjectTracker::update: n must be >= 0 (is ", n, ")");
    require(n == 0 || v, "ObjectTracker::update: null vector array");
    require(std::isfinite(dt) && dt > 0,
            "ObjectTracker::update: dt must be positive and finite (is ", dt, ")");
    require(T_curr_prev.matrix().allFinite(), "ObjectTracker::update: T_curr_prev is not finite");
    require(std::isfinite(ego.speed) && std::isfinite(ego.yaw_rate),
            "ObjectTracker::update: ego speed and yaw rate must be finite");
    require(std::isfinite(ego.half_width) && ego.half_width >= 0,
            "ObjectTracker::update: ego half_width must be finite and >= 0 (is ", ego.half_width,
            ")");
    require(std::isfinite(ego.horizon) && ego.horizon >= 0 && ego.horizon <= 60,
            "ObjectTracker::update: ego horizon must be in [0, 60] s (is ", ego.horizon, ")");
    for (int i = 0; i < n; ++i) {
      const ObjectVector& o = v[i];
      require(o.position.allFinite() && o.velocity.allFinite() && o.position_cov.allFinite() &&
                  o.velocity_cov.allFinite(),
              "ObjectTracker::update: vector ", i, " (feature ", o.feature_id, ") is not finite");
    }
    selectMoving(v, n);
    link(v);
    buildClusters(v);
    track(T_curr_prev, dt, ego, out);
  }

  /// Per input vector of the last update: the id of its object, or kNoObject.
  const std::vector<std::uint32_t>& vectorObjectIds() const noexcept { return ids_; }

 private:
  struct Cell {
    std::uint64_t key;
    int m;  ///< index into moving_
  };
  struct Acc {
    int root = 0, count = 0;
    double wp = 0, wv = 0;
    Eigen::Vector3d sp = Eigen::Vector3d::Zero(), sv = Eigen::Vector3d::Zero();
    Eigen::Matrix3d cp = Eigen::Matrix3d::Zero(), cv = Eigen::Matrix3d::Zero();
    Eigen::Matrix3d spread_p = Eigen::Matrix3d::Zero(), spread_v = Eigen::Matrix3d::Zero();
    float xmin = 0, xmax = 0, zmin = 0, zmax = 0;
  };
  struct Slot {
    float x, y, z, ux, uy, uz;
    int m;
  };
  struct Pair {
    float d;
    int c, o;
  };

  static std::uint64_t cellKey(std::int64_t ix, std::int64_t iz) {
    return (static_cast<std::uint64_t>(iz + (std::int64_t(1) << 31)) << 32) |
           static_cast<std::uint64_t>(ix + (std::int64_t(1) << 31));
  }
  std::int64_t cellIndex(float c) const {
    const double q = std::floor(double(c) / double(p_.max_distance));
    return static_cast<std::int64_t>(std::max(-1e9, std::min(1e9, q)));
  }

  void selectMoving(const ObjectVector* v, int n) {
    moving_.clear();
    dir_.clear();
    ids_.assign(static_cast<std::size_t>(n), kNoObject);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3f& vel = v[i].velocity;
      const double s2 = vel.cast<double>().squaredNorm();
      const double s = std::sqrt(s2);
      if (!(s >= p_.min_speed)) continue;
      const double var =
          vel.cast<double>().dot(v[i].velocity_cov.cast<double>() * vel.cast<double>()) / s2;
      const double k = p_.min_speed_sigmas;
      if (!(s2 >= k * k * std::max(var, 0.0))) continue;
      moving_.push_back(i);
      dir_.push_back((vel.cast<double>() / s).cast<float>());
    }
  }

  int find(int i) {
    while (parent_[static_cast<std::size_t>(i)] != i) {
      int& pi = parent_[static_cast<std::size_t>(i)];
      pi = parent_[static_cast<std::size_t>(pi)];  // path halving
      i = pi;
    }
    return i;
  }
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);
    parent_[static_cast<std::size_t>(a)] = b;  // the smaller index is the root
  }

  void link(const ObjectVector* v) {
    const int m = static_cast<int>(moving_.size());
    parent_.resize(static_cast<std::size_t>(m));
    cells_.clear();
    for (int k = 0; k < m; ++k) {
      parent_[static_cast<std::size_t>(k)] = k;
      const Eigen::Vector3f& pos = v[moving_[static_cast<std::size_t>(k)]].position;
      cells_.push_back({cellKey(cellIndex(pos.x()), cellIndex(pos.z())), k});
    }
    std::sort(cells_.begin(), cells_.end(), [](const Cell& a, const Cell& b) {
      return a.key < b.key || (a.key == b.key && a.m < b.m);
    });
    // Positions and directions in cell order, for the pair tests.
    sorted_.clear();
    for (const Cell& c : cells_) {
      const auto k = static_cast<std::size_t>(c.m);
      const Eigen::Vector3f& pos = v[moving_[k]].position;
      sorted_.push_back({pos.x(), pos.y(), pos.z(), dir_[k].x(), dir_[k].y(), dir_[k].z(), c.m});
    }
    const float d2max = p_.max_distance * p_.max_distance;
    const float cmin = std::cos(p_.max_angle_deg * 3.14159265358979f / 180.f);
    const auto near = [&](const Slot& a, const Slot& b) {
      const float dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
      return dx * dx + dy * dy + dz * dz <= d2max &&
             a.ux * b.ux + a.uy * b.uy + a.uz * b.uz >= cmin;
    };
    const auto lower = [&](std::uint64_t key) {
      return static_cast<std::size_t>(
          std::lower_bound(cells_.begin(), cells_.end(), key,
                           [](const Cell& c, std::uint64_t k) { return c.key < k; }) -
          cells_.begin());
    };
    // Tests slot i against the slots [jb, je).
    const auto against = [&](std::size_t i, std::size_t jb, std::size_t je) {
      const Slot& si = sorted_[i];
      int ri = find(si.m);
      for (std::size_t j = jb; j < je; ++j) {
        const Slot& sj = sorted_[j];
        if (find(sj.m) == ri || !near(si, sj)) continue;
        unite(si.m, sj.m);
        ri = find(si.m);
      }
    };
    const std::size_t total = cells_.size();
    for (std::size_t b = 0; b < total;) {
      const std::uint64_t key = cells_[b].key;
      std::size_t e = b + 1;
      while (e < total && cells_[e].key == key) ++e;
      // The forward neighbours (ix+1, iz), (ix-1..ix+1, iz+1): each pair of cells once.
      const std::int64_t ix =
          static_cast<std::int64_t>(key & 0xffffffffu) - (std::int64_t(1) << 31);
      const std::int64_t iz = static_cast<std::int64_t>(key >> 32) - (std::int64_t(1) << 31);
      std::size_t nb_begin[2], nb_end[2];
      // (ix+1, iz) directly follows this cell when present.
      nb_begin[0] = e;
      nb_end[0] = e;
      const std::uint64_t right = cellKey(ix + 1, iz);
      while (nb_end[0] < total && cells_[nb_end[0]].key == right) ++nb_end[0];
      // (ix-1 .. ix+1, iz+1) are contiguous in key order.
      const std::uint64_t lo = cellKey(ix - 1, iz + 1), hi = cellKey(ix + 1, iz + 1);
      nb_begin[1] = lower(lo);
      nb_end[1] = nb_begin[1];
      while (nb_end[1] < total && cells_[nb_end[1]].key <= hi) ++nb_end[1];
      for (std::size_t i = b; i < e; ++i) {
        against(i, i + 1, e);  // inside the cell
        against(i, nb_begin[0], nb_end[0]);
        against(i, nb_begin[1], nb_end[1]);
      }
      b = e;
    }
  }

  void buildClusters(const ObjectVector* v) {
    const int m = static_cast<int>(moving_.size());
    // label_[k]: cluster of moving vector k (-1: none); clusters ordered by root = smallest
    // member (moving_ is ascending in the input index).
    label_.assign(static_cast<std::size_t>(m), 0);
    top_.assign(static_cast<std::size_t>(m), -std::numeric_limits<float>::infinity());
    for (int k = 0; k < m; ++k) {
      const auto r = static_cast<std::size_t>(find(k));
      ++label_[r];  // sizes at roots
      top_[r] = std::max(top_[r], v[moving_[static_cast<std::size_t>(k)]].position.y());
    }
    acc_.clear();
    for (int k = 0; k < m; ++k) {
      const int r = find(k);
      if (r == k) {
        const int size = label_[static_cast<std::size_t>(k)];
        label_[static_cast<std::size_t>(k)] = -1;
        if (size >= p_.min_vectors && top_[static_cast<std::size_t>(k)] >= p_.min_top_height) {
          Acc a;
          a.root = k;
          acc_.push_back(a);
          label_[static_cast<std::size_t>(k)] = static_cast<int>(acc_.size()) - 1;
        }
      } else {
        label_[static_cast<std::size_t>(k)] = label_[static_cast<std::size_t>(r)];
      }
    }
    // Means.
    for (int k = 0; k < m; ++k) {
      const int c = label_[static_cast<std::size_t>(k)];
      if (c < 0) continue;
      const ObjectVector& o = v[moving_[static_cast<std::size_t>(k)]];
      Acc& a = acc_[static_cast<std::size_t>(c)];
      const double wp = 1.0 / std::max(double(o.position_cov.trace()), 1e-12);
      const double wv = 1.0 / std::max(double(o.velocity_cov.trace()), 1e-12);
      if (a.count == 0) {
        a.xmin = a.xmax = o.position.x();
        a.zmin = a.zmax = o.position.z();
      }
      ++a.count;
      a.wp += wp;
      a.wv += wv;
      a.sp += wp * o.position.cast<double>();
      a.sv += wv * o.velocity.cast<double>();
      a.cp += wp * o.position_cov.cast<double>();
      a.cv += wv * o.velocity_cov.cast<double>();
      a.xmin = std::min(a.xmin, o.position.x());
      a.xmax = std::max(a.xmax, o.position.x());
      a.zmin = std::min(a.zmin, o.position.z());
      a.zmax = std::max(a.zmax, o.position.z());
    }
    for (Acc& a : acc_) {
      a.sp /= a.wp;
      a.sv /= a.wv;
    }
    // Spreads.
    for (int k = 0; k < m; ++k) {
      const int c = label_[static_cast<std::size_t>(k)];
      if (c < 0) continue;
      const ObjectVector& o = v[moving_[static_cast<std::size_t>(k)]];
      Acc& a = acc_[static_cast<std::size_t>(c)];
      const double wp = 1.0 / std::max(double(o.position_cov.trace()), 1e-12);
      const double wv = 1.0 / std::max(double(o.velocity_cov.trace()), 1e-12);
      const Eigen::Vector3d dp = o.position.cast<double>() - a.sp;
      const Eigen::Vector3d dv = o.velocity.cast<double>() - a.sv;
      a.spread_p.noalias() += wp * dp * dp.transpose();
      a.spread_v.noalias() += wv * dv * dv.transpose();
    }
  }

  void track(const Eigen::Isometry3f& T, float dt, const EgoPath& ego,
             std::vector<TrackedObject>& out) {
    const Eigen::Matrix3f R = T.linear();
    // Predict last frame's objects into this frame.
    for (TrackedObject& o : prev_) {
      const Eigen::Vector3f old = o.position;
      o.position = T * (o.position + o.velocity * dt);
      // The extent moves with the centre (its rotation is neglected).
      o.bounds += Eigen::Vector4f(o.position.x() - old.x(), o.position.x() - old.x(),
                                  o.position.z() - old.z(), o.position.z() - old.z());
      o.position_cov = R * (o.position_cov + o.velocity_cov * (dt * dt)) * R.transpose();
      o.velocity = R * o.velocity;
      o.velocity_cov = R * o.velocity_cov * R.transpose();
    }
    // Candidate matches by distance.
    pairs_.clear();
    const float g2 = p_.match_gate * p_.match_gate;
    for (std::size_t c = 0; c < acc_.size(); ++c) {
      const Eigen::Vector3f pc = acc_[c].sp.cast<float>();
      for (std::size_t o = 0; o < prev_.size(); ++o) {
        const float d2 = (pc - prev_[o].position).squaredNorm();
        if (d2 <= g2) pairs_.push_back({d2, static_cast<int>(c), static_cast<int>(o)});
      }
    }
    std::sort(pairs_.begin(), pairs_.end(), [](const Pair& a, const Pair& b) {
      if (a.d != b.d) return a.d < b.d;
      if (a.c != b.c) return a.c < b.c;
      return a.o < b.o;
    });
    match_c_.assign(acc_.size(), -1);
    match_o_.assign(prev_.size(), -1);
    for (const Pair& pr : pairs_) {
      if (match_c_[static_cast<std::size_t>(pr.c)] >= 0 ||
          match_o_[static_cast<std::size_t>(pr.o)] >= 0)
        continue;
      match_c_[static_cast<std::size_t>(pr.c)] = pr.o;
      match_o_[static_cast<std::size_t>(pr.o)] = pr.c;
    }
    next_.clear();
    cluster_id_.resize(acc_.size());
    for (std::size_t c = 0; c < acc_.size(); ++c) {
      const Acc& a = acc_[c];
      TrackedObject t;
      const int o = match_c_[c];
      if (o >= 0) {
        t.id = prev_[static_cast<std::size_t>(o)].id;
        t.age = prev_[static_cast<std::size_t>(o)].age + 1;
      } else {
        t.id = next_id_++;
        t.age = 0;
      }
      t.vectors = a.count;
      t.missed = 0;
      const double inv_n = 1.0 / a.count;
      t.position = a.sp.cast<float>();
      t.velocity = a.sv.cast<float>();
      t.position_cov = ((a.cp / a.wp) * inv_n + a.spread_p / a.wp).cast<float>();
      t.velocity_cov = ((a.cv / a.wv) * inv_n + a.spread_v / a.wv).cast<float>();
      t.bounds = Eigen::Vector4f(a.xmin, a.xmax, a.zmin, a.zmax);
      cluster_id_[c] = t.id;
      next_.push_back(t);
    }
    for (std::size_t o = 0; o < prev_.size(); ++o) {
      if (match_o_[o] >= 0) continue;
      TrackedObject t = prev_[o];
      if (++t.missed > p_.max_missed) continue;
      ++t.age;
      t.vectors = 0;
      next_.push_back(t);
    }
    std::sort(next_.begin(), next_.end(),
              [](const TrackedObject& a, const TrackedObject& b) { return a.id < b.id; });
    for (TrackedObject& t : next_) {
      t.predicted = t.position + t.velocity * p_.prediction_time;
      collisionCheck(t.position, t.velocity, ego, t.time_to_collision, t.closest_approach,
                     t.closest_time);
    }
    // Object id of every member vector.
    for (std::size_t k = 0; k < moving_.size(); ++k) {
      const int c = label_[k];
      if (c >= 0)
        ids_[static_cast<std::size_t>(moving_[k])] = cluster_id_[static_cast<std::size_t>(c)];
    }
    prev_.swap(next_);
    out.assign(prev_.begin(), prev_.end());
  }

  ClusterParams p_;
  std::uint32_t next_id_ = 1;
  std::vector<int> moving_;           ///< input indices of the moving vectors, ascending
  std::vector<Eigen::Vector3f> dir_;  ///< their unit velocity directions
  std::vector<Cell> cells_;
  std::vector<Slot> sorted_;
  std::vector<int> parent_, label_;
  std::vector<float> top_;  // highest member (y) per cluster root
  std::vector<Acc> acc_;
  std::vector<Pair> pairs_;
  std::vector<int> match_c_, match_o_;
  std::vector<std::uint32_t> ids_, cluster_id_;
  std::vector<TrackedObject> prev_, next_;
};

}  // namespace f6d::objects
