#pragma once
/// @file
/// @brief Procedural textures of the synthetic renderer (f6d/sim): counter-based hashing,
/// band-limited gradient noise (fBm), box-filtered periodic patterns (bricks, tiles, windows),
/// exact chessboards, the wear of paved ground (SurfaceWear: aggregate grain, wear streaks,
/// stains, sealed cracks, repair patches) and the road layout of the ground plane.
///
/// Every texture is a pure function of its parameters, the surface coordinates (s, t) in metres
/// and the footprint w (metres per sample on the surface): the same inputs give the same
/// albedo on every machine and thread. Albedo is a scalar in [0, 1] (the renderer is grey).
///
/// Band limiting (anti-aliasing of distant texture)
/// - Noise: octave k has wavelength lambda_k = wavelength / 2^k; its weight is 1 while
///   lambda_k >= 4 w, falls smoothly to 0 at lambda_k = 2 w and finer octaves are skipped, so
///   distant surfaces show their coarse structure without aliasing (and are cheaper).
/// - Patterns (bricks, tiles, windows, lane marks): the 1D indicator functions are box-filtered
///   analytically over the footprint (exact integral of a pulse train), so thin lines fade to
///   their mean grey instead of flickering.
/// - Chessboards are exact: analytic edges, never filtered, antialiased only by the renderer's
///   supersampling, so the rendered saddle points sit at the true corners.
///
/// Threading: all functions are pure; textures are plain data, safe to share read-only.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "f6d/core/error.hpp"

namespace f6d::sim {

// ----------------------------------------------------------------------------------------------
// Hashing
// ----------------------------------------------------------------------------------------------

/// @brief 64-bit finaliser (splitmix64 style): a bijective, well-mixed hash of x.
inline constexpr std::uint64_t mix64(std::uint64_t x) noexcept {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

/// @brief Order-dependent combination of a running hash h with a value v.
inline constexpr std::uint64_t hashCombine(std::uint64_t h, std::uint64_t v) noexcept {
  return mix64(h ^ mix64(v + 0x632be59bd9b4e019ULL));
}

/// @brief Uniform float in [0, 1) from the top 24 bits of a hash.
inline float hashToUnit(std::uint64_t h) noexcept {
  return static_cast<float>(h >> 40) * (1.0f / 16777216.0f);
}

/// @brief 32-bit hash of an integer lattice point (ix, iy) and a seed (used by the noise).
inline std::uint32_t latticeHash(std::int32_t ix, std::int32_t iy, std::uint32_t seed) noexcept {
  std::uint32_t h = static_cast<std::uint32_t>(ix) * 0x9e3779b1u;
  h ^= static_cast<std::uint32_t>(iy) * 0x85ebca77u;
  h ^= seed * 0xc2b2ae3du;
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return h;
}

/// @brief 32-bit finaliser (murmur3 fmix32): a bijective, well-mixed hash of x.
inline constexpr std::uint32_t mix32(std::uint32_t x) noexcept {
  x ^= x >> 16;
  x *= 0x85ebca6bu;
  x ^= x >> 13;
  x *= 0xc2b2ae35u;
  x ^= x >> 16;
  return x;
}

// ----------------------------------------------------------------------------------------------
// Noise
// ----------------------------------------------------------------------------------------------

namespace detail {

inline float fade5(float t) noexcept {
  return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f);
}
inline float lerp(float a, float b, float t) noexcept {
  return a + (b - a) * t;
}

// Eight unit gradients at 22.5 + k * 45 degrees (none axis-aligned).
inline constexpr float kGradX[8] = {0.9238795f,  0.3826834f,  -0.3826834f, -0.9238795f,
                                    -0.9238795f, -0.3826834f, 0.3826834f,  0.9238795f};
inline constexpr float kGradY[8] = {0.3826834f,  0.9238795f,  0.9238795f,  0.3826834f,
                                    -0.3826834f, -0.9238795f, -0.9238795f, -0.3826834f};

// floor(x) without a library call (x86-64 without SSE4.1 has no rounding instruction): exact
// for |x| < 2^30, std::floor beyond (and for NaN).
inline float fastFloor(float x) noexcept {
#if defined(__x86_64__) && !defined(__SSE4_1__)
  if (!(std::abs(x) < 1073741824.0f)) return std::floor(x);
  const float t = static_cast<float>(static_cast<std::int32_t>(x));
  return t > x ? t - 1.0f : t;
#else
  return std::floor(x);
#endif
}

inline float smoothstep(float e0, float e1, float x) noexcept {
  const float t = std::clamp((x - e0) / (e1 - e0), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

}  // namespace detail

/// @brief 2D gradient noise on the unit lattice, zero mean, values in about [-1, 1].
/// Gradients are picked from eight directions by latticeHash; quintic interpolation.
inline float gradientNoise(float x, float y, std::uint32_t seed) noexcept {
  const float fx = detail::fastFloor(x);
  const float fy = detail::fastFloor(y);
  const auto ix = static_cast<std::int32_t>(fx);
  const auto iy = static_cast<std::int32_t>(fy);
  const float tx = x - fx;
  const float ty = y - fy;
  auto g = [&](std::int32_t i, std::int32_t j, float dx, float dy) {
    const std::uint32_t h = latticeHash(ix + i, iy + j, seed) >> 29;
    return detail::kGradX[h] * dx + detail::kGradY[h] * dy;
  };
  const float n00 = g(0, 0, tx, ty);
  const float n10 = g(1, 0, tx - 1.0f, ty);
  const float n01 = g(0, 1, tx, ty - 1.0f);
  const float n11 = g(1, 1, tx - 1.0f, ty - 1.0f);
  const float u = detail::fade5(tx);
  const float v = detail::fade5(ty);
  return 1.4f * detail::lerp(detail::lerp(n00, n10, u), detail::lerp(n01, n11, u), v);
}

/// @brief gradientNoise and its gradient (d/dx, d/dy) in one pass (same value as gradientNoise).
inline float gradientNoiseD(float x, float y, std::uint32_t seed, float& ddx, float& ddy) noexcept {
  const float fx = detail::fastFloor(x);
  const float fy = detail::fastFloor(y);
  const auto ix = static_cast<std::int32_t>(fx);
  const auto iy = static_cast<std::int32_t>(fy);
  const float tx = x - fx;
  const float ty = y - fy;
  float gx[4], gy[4];
  for (int k = 0; k < 4; ++k) {
    const std::uint32_t h = latticeHash(ix + (k & 1), iy + (k >> 1), seed) >> 29;
    gx[k] = detail::kGradX[h];
    gy[k] = detail::kGradY[h];
  }
  const float n00 = gx[0] * tx + gy[0] * ty;
  const float n10 = gx[1] * (tx - 1.0f) + gy[1] * ty;
  const float n01 = gx[2] * tx + gy[2] * (ty - 1.0f);
  const float n11 = gx[3] * (tx - 1.0f) + gy[3] * (ty - 1.0f);
  const float u = detail::fade5(tx);
  const float v = detail::fade5(ty);
  const float du = 30.0f * tx * tx * (tx - 1.0f) * (tx - 1.0f);
  const float dv = 30.0f * ty * ty * (ty - 1.0f) * (ty - 1.0f);
  const float a = detail::lerp(n00, n10, u);
  const float b = detail::lerp(n01, n11, u);
  const float dax = detail::lerp(gx[0], gx[1], u) + du * (n10 - n00);
  const float dbx = detail::lerp(gx[2], gx[3], u) + du * (n11 - n01);
  const float day = detail::lerp(gy[0], gy[1], u);
  const float dby = detail::lerp(gy[2], gy[3], u);
  ddx = 1.4f * detail::lerp(dax, dbx, v);
  ddy = 1.4f * (detail::lerp(day, dby, v) + dv * (b - a));
  return 1.4f * detail::lerp(a, b, v);
}

/// @brief Weight of a detail of wavelength `lambda` sampled with spacing `footprint`:
/// 1 for lambda >= 4 footprint, 0 for lambda <= 2 footprint, smooth in between.
inline float bandLimitWeight(float lambda, float footprint) noexcept {
  if (!(footprint > 0.0f)) return 1.0f;
  return detail::smoothstep(2.0f, 4.0f, lambda / footprint);
}

/// @brief Band-limited fractal sum of gradient noise (fBm).
///
/// value = sum_k a^k * W_k * noise(R_k (s, t) / lambda_k + o_k) / (0.3 sqrt(sum_k a^2k)), with
/// lambda_k = wavelength / 2^k, a = persistence, R_k a rotation by k * 0.93 rad and o_k an
/// offset (both hide the lattice), W_k = bandLimitWeight(lambda_k, footprint).
/// The result has zero mean and about unit standard deviation (gradientNoise has a standard
/// deviation of 0.30); the normalisation does not depend on the footprint, so fading fine
/// octaves keeps the mean and lowers the variance as a low-pass filter would.
/// @param octaves number of octaves (0 gives 0)
inline float fbm(float s, float t, float wavelength, int octaves, float persistence,
                 float footprint, std::uint32_t seed) noexcept {
  // Rotation by 0.93 rad per octave: cos, sin.
  constexpr float kC = 0.5977584f;
  constexpr float kS = 0.8016752f;
  float c = 1.0f, sn = 0.0f;
  float amp = 1.0f, norm = 0.0f, sum = 0.0f;
  float inv_lambda = 1.0f / wavelength;
  // lambda_k / footprint, halved per octave (exactly bandLimitWeight's ratio).
  const bool limited = footprint > 0.0f;
  float ratio = limited ? wavelength / footprint : 0.0f;
  int k = 0;
  for (; k < octaves; ++k) {
    if (limited && ratio <= 2.0f) break;  // this and every finer octave have weight 0
    norm += amp * amp;
    const float w = limited ? detail::smoothstep(2.0f, 4.0f, ratio) : 1.0f;
    const float x = (c * s - sn * t) * inv_lambda + 17.31f * static_cast<float>(k);
    const float y = (sn * s + c * t) * inv_lambda - 9.71f * static_cast<float>(k);
    sum += amp * w * gradientNoise(x, y, seed + 0x3c6ef372u * static_cast<std::uint32_t>(k));
    amp *= persistence;
    ratio *= 0.5f;
    inv_lambda *= 2.0f;
    const float c2 = c * kC - sn * kS;
    sn = sn * kC + c * kS;
    c = c2;
  }
  for (; k < octaves; ++k) {
    norm += amp * amp;
    amp *= persistence;
  }
  return norm > 0.0f ? sum / (0.30f * std::sqrt(norm)) : 0.0f;
}

// ----------------------------------------------------------------------------------------------
// Box-filtered 1D indicators
// ----------------------------------------------------------------------------------------------

/// @brief Integral over [0, x] of the pulse train that is 1 on [k p, k p + on) (p = period).
inline float pulseIntegral(float x, float period, float on) noexcept {
  const float k = std::floor(x / period);
  const float r = x - k * period;
  return k * on + std::min(r, on);
}

/// @brief Mean of the pulse train (1 on [k p, k p + on)) over [x - w/2, x + w/2];
/// the point value when w is negligible. Exact box filtering of the indicator.
inline float filteredPulse(float x, float period, float on, float w) noexcept {
  if (w < 1e-4f * period) {
    const float r = x - std::floor(x / period) * period;
    return r < on ? 1.0f : 0.0f;
  }
  const float h = 0.5f * w;
  return std::clamp((pulseIntegral(x + h, period, on) - pulseIntegral(x - h, period, on)) / w, 0.0f,
                    1.0f);
}

/// @brief Fraction of [x - w/2, x + w/2] inside [a, b] (the indicator of [a, b) when w ~ 0).
inline float filteredInterval(float x, float a, float b, float w) noexcept {
  if (w < 1e-6f) return (x >= a && x < b) ? 1.0f : 0.0f;
  const float h = 0.5f * w;
  const float overlap = std::min(x + h, b) - std::max(x - h, a);
  return std::clamp(overlap / w, 0.0f, 1.0f);
}

// ----------------------------------------------------------------------------------------------
// Texture
// ----------------------------------------------------------------------------------------------

/// @brief Wear and detail of a real paved surface, multiplied onto a Texture's albedo: aggregate
/// grain, wear streaks along s, stains, sealed cracks and rectangular repair patches. Every
/// amplitude is relative (0.1: the albedo changes by 10 %), 0 switches a layer off (the default
/// SurfaceWear{} changes nothing and costs nothing). Layout: s runs along the surface's main
/// direction (the road), t across it; metres.
///
/// Layers, each band-limited to the footprint w like the rest of this file:
/// - grain: gradient-noise octaves from grain_wavelength down to grain_wavelength /
///   2^(grain_octaves - 1), each octave twice the amplitude of the next coarser one
///   (persistence 2: the amplitude of an octave grows as 1 / wavelength, so every octave adds
///   the same power per unit of 2D frequency area: the flat, white spectrum of a random mosaic
///   of stones, up to the size of the stones). Seen with a footprint w larger than the stones,
///   only the octaves coarser than 2-4 w remain, so the grain's standard deviation falls about
///   in proportion to stone size / w, as averaging (w / size)^2 independent stones does, as
///   long as the coarsest octave is a few times the largest footprint that should still see
///   grain; the mean is kept.
/// - streaks: one octave of gradient noise stretched by streak_length / streak_width along s
///   (wear and tyre marks running along the road), faded once streak_width < 4 w.
/// - stains: one octave of gradient noise at stain_size thresholded at stain_threshold
///   standard deviations (cover about 0.5 erfc(threshold / sqrt 2): 1.0 -> 16 %, 1.5 -> 7 %,
///   2.0 -> 2.3 %), with an edge at least a footprint wide; blended into their mean cover once
///   stain_size < 4 w.
/// - cracks: sealed cracks, lines of width crack_width along the zero crossings of one octave
///   of gradient noise of wavelength crack_spacing (a meandering network), kept only where the
///   noise crosses zero steeply, so the network breaks into separate segments. The line is
///   box-filtered across its local distance |c| / |grad c| (exact for straight lines, as the
///   lane marks); blended into its mean cover once the lines (8 crack_width) or the network
///   (crack_spacing) are finer than 4 w.
/// - patches: per cell of patch_cell x patch_cell metres, with probability patch_probability,
///   one rectangle of patch_min_size..patch_max_size along s (0.7 times that across) inside
///   the cell, its albedo changed by a uniform amount in [patch_low, patch_high] and framed by
///   a sealed joint of patch_joint metres (changed by `cracks`' amount, or -0.5 without
///   cracks). Rectangles are box-filtered exactly; blended into their mean once patch_min_size
///   < 4 w.
struct SurfaceWear {
  float grain = 0.0f;               ///< relative std of the full-detail grain
  float grain_wavelength = 0.032f;  ///< coarsest grain octave (m)
  int grain_octaves = 4;            ///< grain octaves (each half the previous wavelength)
  float streaks = 0.0f;             ///< relative std of the wear streaks
  float streak_length = 6.0f;       ///< wavelength of the streaks along s (m)
  float streak_width = 0.3f;        ///< wavelength of the streaks across s (m)
  float stains = 0.0f;              ///< relative albedo change inside a stain (< 0: darker)
  float stain_size = 0.8f;          ///< wavelength of the stain noise (m)
  float stain_threshold = 1.3f;     ///< threshold in noise standard deviations
  float cracks = 0.0f;              ///< relative albedo change on a crack (< 0: darker)
  float crack_width = 0.025f;       ///< line width (m)
  float crack_spacing = 2.5f;       ///< wavelength of the crack noise (m)
  float patch_probability = 0.0f;   ///< probability of a patch per cell
  float patch_cell = 9.0f;          ///< cell size (m)
  float patch_min_size = 0.8f;      ///< patch length along s, minimum (m)
  float patch_max_size = 3.5f;      ///< patch length along s, maximum (m)
  float patch_low = -0.25f;         ///< relative albedo change of a patch, lowest
  float patch_high = 0.10f;         ///< relative albedo change of a patch, highest
  float patch_joint = 0.04f;        ///< width of the sealed joint around a patch (m)

  bool enabled() const noexcept {
    return grain != 0.0f || streaks != 0.0f || stains != 0.0f || cracks != 0.0f ||
           patch_probability > 0.0f;
  }

  /// Throws InvalidArgument naming the problem when a parameter is out of range.
  void validate() const {
    auto finite = [](float v) { return std::isfinite(v); };
    require(finite(grain) && finite(streaks) && finite(stains) && finite(cracks) &&
                finite(patch_low) && finite(patch_high),
            "sim::SurfaceWear: amplitudes must be finite");
    require(std::abs(grain) <= 1.0f && std::abs(streaks) <= 1.0f && stains >= -1.0f &&
                cracks >= -1.0f && patch_low >= -1.0f && patch_low <= patch_high,
            "sim::SurfaceWear: amplitudes out of range (|grain|, |streaks| <= 1; stains, "
            "cracks, patch_low >= -1; patch_low <= patch_high)");
    require(grain_wavelength > 0.0f && grain_octaves >= 1 && grain_octaves <= 12,
            "sim::SurfaceWear: grain needs wavelength > 0 and 1..12 octaves (got ",
            grain_wavelength, ", ", grain_octaves, ")");
    require(streak_length > 0.0f && streak_width > 0.0f && stain_size > 0.0f &&
                crack_width > 0.0f && crack_spacing > 0.0f && finite(stain_threshold),
            "sim::SurfaceWear: streak, stain and crack sizes must be > 0 and thresholds finite");
    require(patch_probability >= 0.0f && patch_probability <= 1.0f,
            "sim::SurfaceWear: patch_probability must be in [0, 1], got ", patch_probability);
    require(patch_probability == 0.0f ||
                (patch_min_size > 0.0f && patch_min_size <= patch_max_size && patch_joint >= 0.0f &&
                 patch_max_size + patch_joint <= 0.8f * patch_cell),
            "sim::SurfaceWear: patches need 0 < min_size <= max_size and max_size + joint <= "
            "0.8 cell (min ",
            patch_min_size, ", max ", patch_max_size, ", joint ", patch_joint, ", cell ",
            patch_cell, ")");
  }

  /// @brief Albedo factor (about 1) at (s, t) for footprint w; sd: the surface's noise seed.
  float factor(float s, float t, float w, std::uint32_t sd) const noexcept {
    float f = 1.0f;
    if (grain != 0.0f && grain_wavelength > 2.0f * w)
      f *= 1.0f + grain * fbm(s, t, grain_wavelength, grain_octaves, 2.0f, w, sd ^ 0x1b873593u);
    if (streaks != 0.0f && streak_width > 2.0f * w) {
      // One octave stretched along s (the streaks follow s; no rotation).
      const float wt = bandLimitWeight(streak_width, w);
      f *= 1.0f + streaks * wt *
                      gradientNoise(s / streak_length, t / streak_width, sd ^ 0x2f0b3c61u) *
                      (1.0f / 0.30f);
    }
    if (stains != 0.0f)
      f *= 1.0f + stains * blobCover(s, t, w, stain_size, stain_threshold, sd ^ 0x68e31da4u);
    if (cracks != 0.0f) f *= 1.0f + cracks * crackCover(s, t, w, sd);
    if (patch_probability > 0.0f) f *= patchFactor(s, t, w, sd);
    return f;
  }

  /// @brief Cover in [0, 1] of stains: gradient noise of wavelength `size` above `threshold`
  /// standard deviations, an edge at least a footprint wide, darkest at the core (cover 1 at
  /// threshold + 1).
  static float blobCover(float s, float t, float w, float size, float threshold,
                         std::uint32_t sd) noexcept {
    const float wt = bandLimitWeight(size, w);
    float c = 0.0f;
    if (wt > 0.0f) {
      const float inv = 1.0f / size;
      const float n = gradientNoise(s * inv, t * inv, sd) * (1.0f / 0.30f);  // unit std
      // The unit-std noise changes by about 4.5 per wavelength: the edge spans max(w, size/20).
      const float e = 4.5f * std::max(w, 0.05f * size) * inv;
      const float edge = detail::smoothstep(threshold - 0.5f * e, threshold + 0.5f * e, n);
      c = edge * (0.6f + 0.4f * std::clamp(n - threshold, 0.0f, 1.0f));
      if (wt >= 1.0f) return c;
    }
    return c * wt + (1.0f - wt) * blobMean(threshold);
  }

  /// Mean of blobCover over a large area (Gaussian approximation of the noise: the cover above
  /// the threshold times the mean depth 0.6 + 0.4 E[min(n - threshold, 1) | n > threshold]).
  static float blobMean(float threshold) noexcept {
    return upperTail(threshold) * (0.6f + 0.4f / std::max(1.25f, threshold + 0.8f));
  }

  /// @brief P(N > x) of a standard normal N.
  static float upperTail(float x) noexcept { return 0.5f * std::erfc(x * 0.70710678f); }

  /// Cover of sealed cracks in [0, 1] (see the struct comment).
  float crackCover(float s, float t, float w, std::uint32_t sd) const noexcept {
    // Mean line cover: kDensity lines of width crack_width per crack_spacing (measured: the
    // mean of this function at w = 0 over 2 10^6 samples of 400 m x 400 m, 0.0068 for the
    // asphalt below against 0.0067 from this formula).
    constexpr float kDensity = 0.50f;
    constexpr float kKeep = 2.0f;  // |grad c|^2 (lattice units) where lines start to show
    const float mean = std::min(1.0f, kDensity * crack_width / crack_spacing);
    // Resolved while the network is (crack_spacing >= 4 w) and while a line still darkens a
    // footprint by a quarter of its amount (w <= 4 crack_width); faded into the mean after.
    const float wt = bandLimitWeight(std::min(crack_spacing, 8.0f * crack_width), w);
    if (!(wt > 0.0f)) return mean;
    // Value and gradient of the crack noise c (lattice spacing crack_spacing).
    const float inv = 1.0f / crack_spacing;
    float gx, gy;
    const float c = gradientNoiseD(s * inv, t * inv, sd ^ 0x7a4f2c19u, gx, gy);
    const float g2 = gx * gx + gy * gy;  // |grad c|^2 in lattice units
    // Lines where the noise crosses zero steeply: the network breaks into segments and the
    // small rings around shallow extrema vanish.
    float line = 0.0f;
    const float h = 0.5f * crack_width;
    // |d| = |c| crack_spacing / |grad c| < h + w is needed, and |grad c|^2 >= kKeep.
    if (g2 > kKeep && c * c * crack_spacing * crack_spacing < (h + w) * (h + w) * g2) {
      const float keep = detail::smoothstep(kKeep, kKeep + 0.3f, g2);
      const float d = c * crack_spacing / std::sqrt(g2);  // signed distance to the line (m)
      line = keep * filteredInterval(d, -h, h, w);
    }
    return mean + wt * (line - mean);
  }

  /// Albedo factor of the repair patches (1 outside; see the struct comment).
  float patchFactor(float s, float t, float w, std::uint32_t sd) const noexcept {
    const float joint = cracks != 0.0f ? cracks : -0.5f;
    const float inv_cell = 1.0f / patch_cell;
    const float cs = std::floor(s * inv_cell);
    const float ct = std::floor(t * inv_cell);
    const std::uint32_t h0 =
        latticeHash(static_cast<std::int32_t>(cs), static_cast<std::int32_t>(ct), sd ^ 0x4cf5ad43u);
    const auto unit = [](std::uint32_t h) {
      return static_cast<float>(h >> 8) * (1.0f / 16777216.0f);
    };
    const float a = patch_min_size, b = patch_max_size;
    const float wt = bandLimitWeight(patch_min_size, w);
    if (!(wt > 0.0f)) return patchMean();
    float exact = 1.0f;
    if (unit(h0) < patch_probability) {
      const std::uint32_t h1 = mix32(h0 ^ 0x9e3779b9u);
      const std::uint32_t h2 = mix32(h1 ^ 0x85ebca6bu);
      const std::uint32_t h3 = mix32(h2 ^ 0xc2b2ae35u);
      const float ls = a + (b - a) * unit(h1);
      const float lt = 0.7f * ls;
      const float margin = 0.1f * patch_cell + 0.5f * patch_joint;
      const float s0 = cs * patch_cell + margin + (patch_cell - 2.0f * margin - ls) * unit(h2);
      const float t0 = ct * patch_cell + margin + (patch_cell - 2.0f * margin - lt) * unit(h3);
      const float change = patch_low + (patch_high - patch_low) * unit(mix32(h3 ^ 0x27d4eb2fu));
      const float hj = 0.5f * patch_joint;
      const float outer = filteredInterval(s, s0 - hj, s0 + ls + hj, w) *
                          filteredInterval(t, t0 - hj, t0 + lt + hj, w);
      if (outer > 0.0f) {
        const float inner = filteredInterval(s, s0 + hj, s0 + ls - hj, w) *
                            filteredInterval(t, t0 + hj, t0 + lt - hj, w);
        exact = 1.0f + change * inner + joint * (outer - inner);
      }
    }
    if (wt >= 1.0f) return exact;
    const float mean = patchMean();
    return mean + wt * (exact - mean);
  }

  /// Mean of patchFactor over a large area: 1 + p E[area change + joint area joint change] /
  /// cell^2, with E[0.7 L^2] = 0.7 (a^2 + a b + b^2) / 3 for L uniform in [a, b] and the joint
  /// area about perimeter (3.4 E[L]) times its width.
  float patchMean() const noexcept {
    const float joint = cracks != 0.0f ? cracks : -0.5f;
    const float a = patch_min_size, b = patch_max_size;
    const float area = 0.7f * (a * a + a * b + b * b) / 3.0f;
    const float joint_area = 1.7f * (a + b) * patch_joint;
    return 1.0f + patch_probability *
                      (area * 0.5f * (patch_low + patch_high) + joint_area * joint) /
                      (patch_cell * patch_cell);
  }
};

/// The pattern drawn over the base noise of a Texture.
enum class Pattern : std::uint8_t {
  kNoise,    ///< base albedo + fBm only
  kBricks,   ///< running-bond bricks: cells period_s x period_t, mortar feature_s / feature_t wide
  kTiles,    ///< square grid of tiles with grout lines feature_s / feature_t wide
  kWindows,  ///< facade: windows feature_s x feature_t centred in cells period_s x period_t
  kChessboard,  ///< exact chessboard (rows x cols squares of `square`, white `margin`)
};

/// @brief A procedural surface texture, evaluated at face coordinates (s, t) in metres.
///
/// Face coordinates run from the face's corner: for boxes, s and t are the box-local
/// coordinates of the hit point measured from the face's minimum corner (see scene.hpp).
/// For kChessboard, square (r, c) covers s in [margin + c q, margin + (c+1) q) and t in
/// [margin + r q, margin + (r+1) q) (q = square); it is black (pattern_albedo) when r + c is
/// even, white (albedo) otherwise; the margin is white. No noise is added to a chessboard.
struct Texture {
  Pattern pattern = Pattern::kNoise;
  float albedo = 0.5f;          ///< mean albedo of the base material, in [0, 1]
  float contrast = 0.04f;       ///< standard deviation of the fBm noise (albedo units)
  float wavelength = 1.0f;      ///< wavelength of the coarsest noise octave (m)
  int octaves = 7;              ///< number of noise octaves (each half the previous wavelength)
  float persistence = 0.75f;    ///< amplitude ratio between successive octaves
  std::uint32_t seed = 1;       ///< noise seed
  float pattern_albedo = 0.2f;  ///< mortar / grout / window / black-square albedo
  float period_s = 1.0f;        ///< pattern cell size along s (m)
  float period_t = 1.0f;        ///< pattern cell size along t (m)
  float feature_s = 0.05f;      ///< line width (bricks, tiles) or window width (windows) along s
  float feature_t = 0.05f;      ///< same along t
  float variation = 0.08f;      ///< albedo variation between cells (bricks, tiles, windows)
  int rows = 9;                 ///< chessboard squares (vertical, along t)
  int cols = 9;                 ///< chessboard squares (horizontal, along s)
  float square = 0.08f;         ///< chessboard square size (m)
  float margin = 0.04f;         ///< chessboard white border (m)
  SurfaceWear wear;             ///< wear and detail of a paved surface (default: none)

  /// Plain noise material.
  static Texture noise(float albedo, float contrast, float wavelength, std::uint32_t seed,
                       int octaves = 7, float persistence = 0.75f) {
    Texture t;
    t.albedo = albedo;
    t.contrast = contrast;
    t.wavelength = wavelength;
    t.seed = seed;
    t.octaves = octaves;
    t.persistence = persistence;
    return t;
  }
  /// Running-bond bricks (brick length x height in metres, mortar width).
  static Texture bricks(float albedo, float mortar_albedo, float length, float height, float mortar,
                        std::uint32_t seed) {
    Texture t = noise(albedo, 0.03f, 0.8f, seed, 7, 0.8f);
    t.pattern = Pattern::kBricks;
    t.pattern_albedo = mortar_albedo;
    t.period_s = length;
    t.period_t = height;
    t.feature_s = t.feature_t = mortar;
    return t;
  }
  /// Square tiles (paving stones, lab floors).
  static Texture tiles(float albedo, float grout_albedo, float size, float grout,
                       std::uint32_t seed) {
    Texture t = noise(albedo, 0.035f, 1.5f, seed, 8, 0.8f);
    t.pattern = Pattern::kTiles;
    t.pattern_albedo = grout_albedo;
    t.period_s = t.period_t = size;
    t.feature_s = t.feature_t = grout;
    return t;
  }
  /// Facade with a regular grid of windows.
  static Texture windows(float wall_albedo, float window_albedo, float cell_s, float cell_t,
                         float win_s, float win_t, std::uint32_t seed) {
    Texture t = noise(wall_albedo, 0.035f, 2.0f, seed, 8, 0.8f);
    t.pattern = Pattern::kWindows;
    t.pattern_albedo = window_albedo;
    t.period_s = cell_s;
    t.period_t = cell_t;
    t.feature_s = win_s;
    t.feature_t = win_t;
    t.variation = 0.12f;
    return t;
  }
  /// @brief Aged dense asphalt (stones up to about 11 mm in a bitumen mortar), base albedo
  /// `albedo`, s along the road: mottling, aggregate grain, wear streaks along s, stains,
  /// sealed cracks and repair patches. Stains, cracks and patches darken the mean by about 2 %.
  /// Figures (relative amplitudes are fractions of the albedo):
  /// - mottling: 12 % std, 3 m down to 4.7 cm with equal amplitude per octave: the shade
  ///   differences of aged asphalt (binder ageing, moisture, dirt) seen at metre scale;
  /// - grain: 20 % std at full detail: lighter stones exposed by wear in the dark mortar;
  ///   octaves of 9.6 cm down to 1.2 cm wavelength (features down to about 6 mm, the chips);
  ///   the coarse octaves keep the averaged grain of footprints up to about 2.4 cm;
  /// - streaks: 5 % std, 15 m along by 0.7 m across: wheel paths, polished and soiled by
  ///   tyres (a tyre is 0.2 m wide, its lateral wander a few tenths of a metre);
  /// - stains: 18 % darker, blobs of about a third of 0.7 m, 11 % cover: oil drips and damp;
  /// - cracks: 55 % darker (sealant bitumen is about half as bright as aged asphalt), 4 cm wide
  ///   (sealant bands are 3-5 cm), network of about 3 m: transverse and longitudinal cracks;
  /// - patches: half the 9 m x 9 m cells hold one, 0.8 m to 3.5 m long: pothole repairs and
  ///   utility cuts, 25 % darker (fresh binder) to 10 % lighter (older, bleached), framed by a
  ///   4 cm sealed joint.
  static Texture asphalt(float albedo, std::uint32_t seed) {
    Texture t = noise(albedo, 0.12f * albedo, 3.0f, seed, 7, 1.0f);
    SurfaceWear& w = t.wear;
    w.grain = 0.20f;
    w.grain_wavelength = 0.096f;
    w.grain_octaves = 4;
    w.streaks = 0.05f;
    w.streak_length = 15.0f;
    w.streak_width = 0.7f;
    w.stains = -0.18f;
    w.stain_size = 0.7f;
    w.stain_threshold = 1.2f;
    w.cracks = -0.55f;
    w.crack_width = 0.04f;
    w.crack_spacing = 3.0f;
    w.patch_probability = 0.5f;
    w.patch_cell = 9.0f;
    w.patch_min_size = 0.8f;
    w.patch_max_size = 3.5f;
    w.patch_low = -0.25f;
    w.patch_high = 0.10f;
    w.patch_joint = 0.04f;
    return t;
  }
  /// @brief Concrete paving slabs (size x size, grout joints) with sand grain, shade differences
  /// between slabs and small dark spots. Figures: the tiles' mottling (0.035 albedo std) down
  /// to 2.3 cm with equal amplitude per octave; sand grain 12 % std at 1.2 cm wavelength
  /// (features of a few mm, exposed sand of a weathered slab); spots 35 % darker, about 3 cm,
  /// 2.3 % cover (dirt, chewing gum).
  static Texture pavers(float albedo, float grout_albedo, float size, float grout,
                        std::uint32_t seed) {
    Texture t = tiles(albedo, grout_albedo, size, grout, seed);
    t.octaves = 7;  // 1.5 m to 2.3 cm; the grain takes over below
    t.persistence = 1.0f;
    t.wear.grain = 0.12f;
    t.wear.grain_wavelength = 0.012f;
    t.wear.grain_octaves = 1;
    t.wear.stains = -0.35f;
    t.wear.stain_size = 0.08f;
    t.wear.stain_threshold = 2.0f;
    return t;
  }
  /// @brief Unpaved ground (soil, grass, gravel): strong grain at centimetre scale and lighter
  /// bare patches of about a metre. Figures: mottling 20 % std, 4 m down to 3 cm; grain 25 %
  /// std at full detail, 6.4 cm down to 0.8 cm (gravel, tufts, clods); bare patches 20 %
  /// lighter, blobs of about half of 1.5 m, 21 % cover.
  static Texture verge(float albedo, std::uint32_t seed) {
    Texture t = noise(albedo, 0.20f * albedo, 4.0f, seed, 8, 0.8f);
    t.wear.grain = 0.25f;
    t.wear.grain_wavelength = 0.064f;
    t.wear.grain_octaves = 4;
    t.wear.stains = 0.20f;
    t.wear.stain_size = 1.5f;
    t.wear.stain_threshold = 0.8f;
    return t;
  }
  /// Exact chessboard of rows x cols squares.
  static Texture chessboard(int rows, int cols, float square, float margin, float white = 0.9f,
                            float black = 0.06f) {
    Texture t;
    t.pattern = Pattern::kChessboard;
    t.rows = rows;
    t.cols = cols;
    t.square = square;
    t.margin = margin;
    t.albedo = white;
    t.pattern_albedo = black;
    t.contrast = 0.0f;
    return t;
  }

  /// Throws InvalidArgument naming the problem when a parameter is out of range.
  void validate() const {
    auto finite = [](float v) { return std::isfinite(v); };
    require(finite(albedo) && finite(contrast) && finite(pattern_albedo) && finite(variation),
            "sim::Texture: albedo, contrast, pattern_albedo and variation must be finite");
    require(wavelength > 0.0f && finite(wavelength), "sim::Texture: wavelength must be > 0, got ",
            wavelength);
    require(octaves >= 0 && octaves <= 24, "sim::Texture: octaves must be in [0, 24], got ",
            octaves);
    require(persistence > 0.0f && persistence <= 1.0f,
            "sim::Texture: persistence must be in (0, 1], got ", persistence);
    if (pattern == Pattern::kBricks || pattern == Pattern::kTiles || pattern == Pattern::kWindows) {
      require(period_s > 0.0f && period_t > 0.0f && feature_s >= 0.0f && feature_t >= 0.0f &&
                  feature_s <= period_s && feature_t <= period_t,
              "sim::Texture: pattern needs 0 < period and 0 <= size <= period (period_s=", period_s,
              ", period_t=", period_t, ", feature_s=", feature_s, ", feature_t=", feature_t, ")");
    }
    wear.validate();
    if (pattern == Pattern::kChessboard) {
      require(rows >= 2 && cols >= 2 && square > 0.0f && margin >= 0.0f,
              "sim::Texture: chessboard needs rows, cols >= 2, square > 0, margin >= 0 (rows=",
              rows, ", cols=", cols, ", square=", square, ", margin=", margin, ")");
    }
  }

  /// @brief Albedo at face coordinates (s, t) (metres) for a sample footprint w (metres).
  /// @param seed_mix varies the noise between surfaces that share the texture
  float evaluate(float s, float t, float w, std::uint32_t seed_mix = 0) const noexcept {
    if (pattern == Pattern::kChessboard) return chessboardAlbedo(s, t);
    const std::uint32_t sd = seed ^ (seed_mix * 0x27d4eb2du);
    const float a = baseAlbedo(s, t, w, sd);
    if (!wear.enabled()) return a;
    return std::clamp(a * wear.factor(s, t, w, sd), 0.0f, 1.0f);
  }

  /// Albedo without the wear layers (sd: seed mixed with the surface's seed_mix).
  float baseAlbedo(float s, float t, float w, std::uint32_t sd) const noexcept {
    const float n =
        contrast != 0.0f ? contrast * fbm(s, t, wavelength, octaves, persistence, w, sd) : 0.0f;
    switch (pattern) {
      case Pattern::kBricks:
      case Pattern::kTiles: {
        const float mh = filteredPulse(t, period_t, feature_t, w);
        const float row = std::floor(t / period_t);
        const bool odd = pattern == Pattern::kBricks && (static_cast<std::int64_t>(row) & 1) != 0;
        const float ss = odd ? s + 0.5f * period_s : s;
        // The row-dependent offset cannot be box-filtered once rows blur into each other.
        const float mv = filteredPulse(ss, period_s, feature_s, w);
        const float mortar = 1.0f - (1.0f - mh) * (1.0f - mv);
        const float cell_w = bandLimitWeight(std::min(period_s, period_t), w);
        const float cell = variation * cell_w * cellVariation(ss, t, sd);
        const float a = albedo + n + cell;
        return std::clamp(a + (pattern_albedo + 0.3f * n - a) * mortar, 0.0f, 1.0f);
      }
      case Pattern::kWindows: {
        const float os = 0.5f * (period_s - feature_s);
        const float ot = 0.5f * (period_t - feature_t);
        const float cov = filteredPulse(s - os, period_s, feature_s, w) *
                          filteredPulse(t - ot, period_t, feature_t, w);
        const float cell_w = bandLimitWeight(std::min(period_s, period_t), w);
        const float win = pattern_albedo + variation * cell_w * cellVariation(s, t, sd) + 0.3f * n;
        const float a = albedo + n;
        return std::clamp(a + (win - a) * cov, 0.0f, 1.0f);
      }
      default:
        return std::clamp(albedo + n, 0.0f, 1.0f);
    }
  }

  /// Exact chessboard albedo (no filtering, no noise).
  float chessboardAlbedo(float s, float t) const noexcept {
    const float x = s - margin;
    const float y = t - margin;
    if (x < 0.0f || y < 0.0f) return albedo;
    const float c = std::floor(x / square);
    const float r = std::floor(y / square);
    if (c >= static_cast<float>(cols) || r >= static_cast<float>(rows)) return albedo;
    const bool black = ((static_cast<int>(c) + static_cast<int>(r)) & 1) == 0;
    return black ? pattern_albedo : albedo;
  }

 private:
  // Per-cell albedo offset in [-1, 1] (cell = brick, tile or window containing (s, t)).
  float cellVariation(float s, float t, std::uint32_t sd) const noexcept {
    const auto cs = static_cast<std::int32_t>(std::floor(s / period_s));
    const auto ct = static_cast<std::int32_t>(std::floor(t / period_t));
    return 2.0f * static_cast<float>(latticeHash(cs, ct, sd ^ 0x5bd1e995u) >> 8) *
               (1.0f / 16777216.0f) -
           1.0f;
  }
};

// ----------------------------------------------------------------------------------------------
// Road layout of the ground plane
// ----------------------------------------------------------------------------------------------

/// @brief A straight road on the ground (axis-aligned in the world's x-z plane).
/// axis 0: the road runs along world z, its centre line at x = center;
/// axis 1: the road runs along world x, its centre line at z = center.
/// [begin, end] bounds the road along its direction.
struct RoadStrip {
  int axis = 0;
  float center = 0.0f;
  float width = 7.0f;
  float begin = -1e6f;
  float end = 1e6f;

  /// Lateral and longitudinal coordinates of a ground point (x, z) for this road.
  float lateral(float x, float z) const noexcept { return axis == 0 ? x : z; }
  float along(float x, float z) const noexcept { return axis == 0 ? z : x; }
  bool contains(float x, float z) const noexcept {
    const float a = along(x, z);
    return std::abs(lateral(x, z) - center) <= 0.5f * width && a >= begin && a <= end;
  }
  /// Distance (m) from (x, z) to the road's surface (0 inside).
  float distance(float x, float z) const noexcept {
    const float dl = std::max(0.0f, std::abs(lateral(x, z) - center) - 0.5f * width);
    const float a = along(x, z);
    const float da = std::max({0.0f, begin - a, a - end});
    return std::sqrt(dl * dl + da * da);
  }
};

/// @brief A paint mark on the road: a line of `width` centred at `center`, running along
/// the axis (0: along z at x = center; 1: along x at z = center) from begin to end, solid
/// (dash = 0) or dashed (dash metres painted, gap metres empty, starting at `phase`).
/// A dashed mark of large width and short dashes makes a zebra crossing.
/// With skip_junctions, the mark is not painted inside a road of the other axis.
struct Marking {
  int axis = 0;
  float center = 0.0f;
  float width = 0.15f;
  float begin = -1e6f;
  float end = 1e6f;
  float dash = 0.0f;
  float gap = 0.0f;
  float phase = 0.0f;
  bool skip_junctions = true;
};

/// @brief The ground: roads (asphalt + paint), sidewalks along the roads, and an off-road
/// surface elsewhere. Evaluated at world ground coordinates (x, z); the asphalt of each road in
/// that road's own coordinates (s = RoadStrip::along, t = RoadStrip::lateral), so its wear
/// streaks run along the road. Default materials: aged asphalt of albedo 0.30, paint 0.80,
/// concrete slabs 0.52 (30 cm, 1.5 cm grout of 0.34), verge 0.40.
struct GroundLayout {
  Texture asphalt = Texture::asphalt(0.30f, 101);
  Texture paint = Texture::noise(0.80f, 0.03f, 1.0f, 102, 7, 0.8f);
  Texture sidewalk = Texture::pavers(0.52f, 0.34f, 0.3f, 0.015f, 103);
  Texture offroad = Texture::verge(0.40f, 104);
  float sidewalk_width = 2.5f;
  std::vector<RoadStrip> roads;
  std::vector<Marking> markings;

  void validate() const {
    asphalt.validate();
    paint.validate();
    sidewalk.validate();
    offroad.validate();
    require(sidewalk_width >= 0.0f, "sim::GroundLayout: sidewalk_width must be >= 0");
    for (const auto& r : roads)
      require((r.axis == 0 || r.axis == 1) && r.width > 0.0f && r.begin <= r.end,
              "sim::GroundLayout: road needs axis 0 or 1, width > 0, begin <= end");
    for (const auto& m : markings)
      require((m.axis == 0 || m.axis == 1) && m.width > 0.0f && m.begin <= m.end &&
                  m.dash >= 0.0f && m.gap >= 0.0f && (m.dash == 0.0f || m.dash + m.gap > 0.0f),
              "sim::GroundLayout: marking needs axis 0 or 1, width > 0, begin <= end, dash, "
              "gap >= 0");
  }

  /// @brief Albedo of the ground at (x, z) for a footprint w (metres).
  float evaluate(float x, float z, float w) const noexcept {
    int road = -1;
    float dmin = std::numeric_limits<float>::infinity();
    for (std::size_t k = 0; k < roads.size(); ++k) {
      if (roads[k].contains(x, z)) {
        road = static_cast<int>(k);
        break;
      }
      dmin = std::min(dmin, roads[k].distance(x, z));
    }
    if (road < 0) {
      if (dmin <= sidewalk_width) return sidewalk.evaluate(x, z, w);
      return offroad.evaluate(x, z, w);
    }
    // Asphalt in the road's own coordinates (s along it, t across), paved separately: a
    // junction belongs to the first road that contains it.
    const RoadStrip& rs = roads[static_cast<std::size_t>(road)];
    const float base =
        asphalt.evaluate(rs.along(x, z), rs.lateral(x, z), w, static_cast<std::uint32_t>(road));
    float cov = 0.0f;
    for (const auto& m : markings) {
      const float lat = m.axis == 0 ? x : z;
      const float al = m.axis == 0 ? z : x;
      const float hw = 0.5f * (m.width + w);
      if (std::abs(lat - m.center) > hw || al < m.begin - w || al > m.end + w) continue;
      if (m.skip_junctions) {
        bool junction = false;
        for (const auto& r : roads)
          if (r.axis != m.axis && r.contains(x, z)) junction = true;
        if (junction) continue;
      }
      float c = filteredInterval(lat, m.center - 0.5f * m.width, m.center + 0.5f * m.width, w) *
                filteredInterval(al, m.begin, m.end, w);
      if (m.dash > 0.0f) c *= filteredPulse(al - m.phase, m.dash + m.gap, m.dash, w);
      cov = std::max(cov, c);
    }
    if (cov <= 0.0f) return base;
    return base + (paint.evaluate(x, z, w) - base) * cov;
  }
};

}  // namespace f6d::sim
