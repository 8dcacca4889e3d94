#pragma once
// Helpers shared by the garment commands (garment recognize, eval garment and its unseen-garment part).
#include "mrf3d/garment/garment_database.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/util/random.h"
#include "mrf3d/util/write_line_plot.h"

namespace mrf3d::cli {

// The domain gap's material: between two neighbouring database materials (t in [0.25, 0.75] of the way), or, with
// one database material, that one perturbed by ±(10–25)%: never a database setting. Named "gap<index>".
GarmentMaterial gap_material(const std::vector<GarmentMaterial>& db, Rng& rng, int index);

// The rest mesh grey, with the vertices within 2 % of its extent of the predicted grasp point red and of the true
// one yellow (the seed's Fig. 4.11 colours); a vertex of -1 is not painted.
TriangleMesh marked_rest_mesh(const TriangleMesh& rest, int predicted, int truth);

// The empirical CDF of geodesic errors [m] as a plot series in cm: the fraction of captures with an error at most x
// (a step per capture).
PlotSeries error_cdf_series(std::vector<double> errors, const std::string& label);

// Mean and median of a list (0 for an empty one).
double mean_of(const std::vector<double>& v);
double median_of(std::vector<double> v);

}  // namespace mrf3d::cli
