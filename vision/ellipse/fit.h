#pragma once

/// @file
/// Direct least-squares ellipse fitting: Maini's EDFE (the default), Fitzgibbon's B2AC and
/// Halíř–Flusser, with an optional geometric (orthogonal-distance) refinement. See
/// docs/vision.md for the methods and their measured accuracy.
///
/// Every fitter is real-time safe: no allocation, no lock, no exception; fixed-size Eigen
/// matrices only. Degenerate input is reported through FitStatus, never by a NaN.

#include <cstdint>
#include <span>
#include <string>

#include "vision/ellipse/ellipse.h"

namespace cubreach::vision {

enum class FitMethod {
  /// Maini 2006, "Enhanced direct least square fitting of ellipses": the 6 × 6 generalised
  /// eigenproblem of Fitzgibbon on data normalised into [−1, 1]², with perturbation
  /// averaging when the scatter matrix is too ill-conditioned to locate the eigenvalue.
  kEdfe,
  /// Fitzgibbon, Pilu & Fisher 1999 as published: eig(S, C) on raw coordinates, keeping the
  /// positive finite eigenvalue. Fails (kNoSolution) where the paper's method fails.
  kB2ac,
  /// Halíř & Flusser 1998 as published: the reduced 3 × 3 eigenproblem on raw coordinates.
  kHalirFlusser,
};
const char* ToString(FitMethod method);

struct FitOptions {
  FitMethod method{FitMethod::kEdfe};
  /// Refine the algebraic fit by minimising orthogonal distances (Levenberg–Marquardt over
  /// centre, axes and angle). The refined fit is kept only when it lowers the cost.
  bool refine{false};
  int refine_max_iterations{30};
  /// Compute FitResult::rms_distance (N exact point-to-ellipse distances).
  bool compute_rms{true};
  /// Compute FitResult::condition_number for B2AC and Halíř–Flusser (a 6 × 6 eigenvalue
  /// problem of its own; EDFE has it for free).
  bool compute_condition{true};

  /// EDFE: below this reciprocal condition number of the normalised scatter matrix
  /// (λmin/λmax) the eigenvalue cannot be located reliably and the fit is averaged over
  /// `perturbation_replicates` copies of the data with Gaussian noise of standard deviation
  /// `perturbation_sigma` (in normalised units, i.e. fractions of the half-range of the data).
  double ill_conditioned_rcond{1e-13};
  int perturbation_replicates{10};
  double perturbation_sigma{1e-6};
  std::uint64_t perturbation_seed{0x2545F4914F6CDD1Dull};

  /// A fit whose RMS Sampson distance exceeds `non_elliptic_ratio` times that of the best
  /// unconstrained conic, when that conic is not an ellipse, is rejected as kNotAnEllipse
  /// (the points lie on a hyperbola, a parabola or a pair of lines, not on an ellipse).
  double non_elliptic_ratio{8.0};
};

enum class FitStatus {
  kOk,
  kTooFewPoints,     ///< fewer than 5 points
  kNonFinite,        ///< a coordinate is NaN, infinite or beyond ±1e15
  kCollinear,        ///< all points on one line (or all the same point)
  kUnderdetermined,  ///< the points do not determine one conic (e.g. fewer than 5 distinct)
  kNotAnEllipse,     ///< the points lie on a conic that is not an ellipse
  kNoSolution,       ///< the eigenproblem gave no elliptic solution (B2AC, Halíř–Flusser)
  /// The coordinates are too large for the points' spread: double precision resolves less
  /// than a millionth of it (e.g. a 40 × 20 px ellipse at 1e12), or, for B2AC and
  /// Halíř–Flusser (raw coordinates), the points are beyond 500 half-ranges from the origin.
  kImprecise,
};
const char* ToString(FitStatus status);

struct FitResult {
  FitStatus status{FitStatus::kTooFewPoints};
  Ellipse ellipse{};  ///< valid when ok()
  Conic conic{};      ///< of the algebraic fit, original coordinates, 4ac − b² = 1
  int num_points{0};
  /// cond₂ of the scatter matrix the method solved (normalised for EDFE, raw otherwise);
  /// Maini's stability measure.
  double condition_number{0.0};
  bool perturbed{false};     ///< EDFE took the perturbation-averaging path
  int refine_iterations{0};  ///< Levenberg–Marquardt iterations accepted (0 = none)
  double rms_distance{0.0};  ///< RMS orthogonal distance of the points to `ellipse` [px]
  bool ok() const { return status == FitStatus::kOk; }
};

/// Fits an ellipse to `points`. Real-time safe.
FitResult FitEllipse(std::span<const Point2d> points, const FitOptions& options = {});

/// A sentence for a failed fit, e.g. "too few points (4; at least 5 are needed)".
std::string DescribeFailure(const FitResult& result);

/// Refines `start` by orthogonal-distance least squares; returns the iterations accepted and
/// leaves `start` unchanged when no step lowers the cost. Real-time safe.
int RefineEllipseGeometric(std::span<const Point2d> points, int max_iterations, Ellipse* start);

/// RMS orthogonal distance of `points` to `ellipse` [px]. Real-time safe.
double RmsDistance(std::span<const Point2d> points, const Ellipse& ellipse);

}  // namespace cubreach::vision
