// Light-side beams: which triangles (one-vertex chains) or triangle pairs (two-vertex chains)
// can light a receiver point at all, found once per light instead of at every shading point.
//
// The light's side of a chain does not depend on the receiver. From the light (a point, or the
// box of an area light) the build follows every triangle, or every pair (A next to the light,
// B next to the receiver), that light can leave the light through, and bounds where its light
// goes next: a *beam*, the rays leaving a region Q of the receiver-side triangle in a cone of
// directions. Pieces P of the light-side triangle (sub-triangles, 4-way splits) are refined
// until the beam is narrow, so that a beam bounds little more than the light the piece sends:
//   * at A (or the one vertex), the directions from the light to P and P's normals bound the
//     scattered directions (scatter_cone.hpp), kept where they reach the side of A's plane the
//     law sends light to;
//   * for a pair, Q is P's footprint on B: the ray parameter to B's plane and B's barycentrics
//     along those directions are bounded by interval arithmetic, and the box they give is clipped
//     to the triangle. The chords from P to Q (their cone, or for touching pieces their positive
//     hull) must meet the scattered directions; they and Q's normals bound the outgoing
//     directions at B, kept where they reach the side of B's plane the law allows.
// Every admissible path (METHOD.md section 2, within the solver's residual and inside
// tolerances) leaves its receiver-side vertex along a direction of some beam of its pair, so a
// receiver point outside every beam of a candidate has no path through it: the search returns
// exactly the paths of exhaustive enumeration (tested, image bit for bit).
//
// Per shading point, beams are found through a BVH over their boxes (each beam clipped to the
// bounding boxes of the scene's diffuse receivers), then tested exactly: the point must lie on
// the beam's side of B's plane where that side is certain, the cone of directions from the
// beam's origin (a ball around it) to the point must meet the beam's cone, the law at B must
// allow the direction to the point, and, where the path's Taylor models hold, some ray of the
// piece must pass through the point (its models' cross product with the direction to the point
// must be able to vanish). The side, cone and law are tried first on small single-precision
// records beside the beams, each rounded to a wider test (Cone, Law), so that the beams most
// points reject are rejected without loading them.
#pragma once

#include <atomic>
#include <cmath>
#include <cstdint>
#include <vector>

#include "specpoly/geometry/bvh.hpp"
#include "specpoly/math/constants.hpp"
#include "specpoly/math/taylor.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/render/closed_bodies.hpp"
#include "specpoly/render/scatter_cone.hpp"
#include "specpoly/solver/pair.hpp"

namespace specpoly {

// A specular triangle as the beams see it.
struct BeamTriangle {
    Vec3 p[3];              // corners
    Vec3 n[3];              // unit vertex normals (outside)
    Vec3 g;                 // unit geometric normal oriented like the vertex normals
    double eta = 1.0;       // the index inside (refraction)
    bool one_sided = false; // a conductor that reflects only in front of its shading normals
    bool front_leaning = false;  // every corner normal has n . g >= 0
    int body = -1;          // its closed dielectric body (closed_bodies.hpp), or -1
    std::int64_t face = -1; // the scene's face index
};

struct BeamConfig {
    // Pieces are refined until the beam's direction cone is at most this wide (radians) ...
    double target_half = 0.02;
    // ... or pieces reach 4^-max_depth of their triangle's area ...
    int max_depth = 6;
    // ... or a triangle or pair has been refined into this many pieces (each later piece is
    // emitted as it stands: wider beams, never a lost path; counted in BeamStats::budget_hits).
    // Measured on `ball` (2028 triangles, TT, 64x64, 2 threads): depth 5 / 256 pieces leaves 6.7
    // candidates and 0.54 ms per point (505 pairs at the budget, build 0.88 s, 158k beams); depth
    // 6 / 1024 pieces 3.5 candidates and 0.46 ms (51 at the budget, build 1.04 s, 221k beams).
    // `ring` and `slab` reach the target before either limit.
    int max_pieces = 1024;
    // An area light's beams are built per cell of a light_grid x light_grid grid over its
    // sample parameters (a sample uses its cell's beams); 0: chosen from the light's angular
    // size (Renderer::light_grid).
    int light_grid = 0;
    // The most memory (MiB) the beams one render uses may hold, every table (chain, light,
    // light cell) together, counted as they are built (records, beams, boxes and tree). A table
    // that would pass what is left is built again coarser (twice target_half, half max_pieces:
    // wider beams, never a lost path; counted in RenderStats::beam_coarsened), down to no
    // refinement; past that the render stops with an error naming this option. Measured: a
    // beam costs ~0.9 KiB at the build's peak (Spot as gold, RR, with beams from the back of
    // its faces too: 4.9M beams, 4.6 GB). 0: half the memory the process may use (the
    // machine's, or its container's limit where that is less), so that a render never
    // exhausts it.
    double max_memory_mb = 0.0;
};

struct BeamStats {
    std::uint64_t candidates = 0;   // triangles or pairs the light reaches (at least one beam)
    std::uint64_t beams = 0;
    std::uint64_t pieces = 0;       // refinement nodes examined
    std::uint64_t budget_hits = 0;  // candidates whose refinement stopped at max_pieces
    std::uint64_t unbounded = 0;    // beams with no direction bound (they contain every point)
    int coarsened = 0;              // levels the build was coarsened by to fit max_memory_mb
    double seconds = 0.0;
};

class LightBeams {
  public:
    // k = 1: `near` holds the triangles of chain[0]; k = 2: `near` those of chain[0] (next to the
    // receiver) and `far` those of chain[1] (next to the light). `light`: the box holding every
    // light point (a point light: lo == hi). `receivers`: boxes holding every receiver point.
    // Builds on `threads` threads (the result does not depend on the count). A set `cancel` flag
    // stops the build within one light-side triangle, and the beams are then incomplete (they
    // must not be used: complete() false). `max_bytes`: the build stops once it holds more
    // (exceeded() true, complete() false; the same for any thread count). `light_media`: the
    // medium of every light point for each closed body (closed_bodies.hpp; Medium::unknown where
    // not known): no beams for light that would reach a triangle of a body, or pass between two
    // of its triangles, through its surface; nullptr: every beam.
    LightBeams(const char *chain, int k, const std::vector<BeamTriangle> &near, const std::vector<BeamTriangle> &far,
               const Box &light, const std::vector<Box> &receivers, const BeamConfig &cfg, int threads,
               const std::atomic<bool> *cancel = nullptr, std::size_t max_bytes = SIZE_MAX,
               const Medium *light_media = nullptr);

    // Calls candidate(f0, f1, uv0, uv1) (scene face indices counted from the receiver; f1 = -1 for
    // one vertex) for every beam that may contain x; a candidate may be reported several times.
    // uv0 and uv1: boxes of the barycentrics on f0 and f1 that hold the vertices there of every
    // admissible path of the beam through x (path_region), so the union of a candidate's boxes
    // holds those of all its paths through x (for one vertex, uv1 is the whole triangle).
    // Returns the number of beams tested.
    template <class F>
    std::uint64_t query(const Vec3 &x, F &&candidate) const;

    [[nodiscard]] const BeamStats &stats() const { return stats_; }
    [[nodiscard]] std::size_t size() const { return beams_.size(); }
    [[nodiscard]] bool complete() const { return complete_; }
    [[nodiscard]] bool exceeded() const { return exceeded_; }
    void set_coarsened(int levels) { stats_.coarsened = levels; }
    // What the table holds once built (bytes).
    [[nodiscard]] std::size_t memory() const {
        return beams_.capacity() * sizeof(Beam) + cones_.capacity() * sizeof(Cone) + laws_.capacity() * sizeof(Law) +
               nodes_.capacity() * sizeof(Node) +
               planes_.capacity() * sizeof(Plane);
    }

  private:
    // A UvBox in single precision, rounded outwards.
    struct UvRecord {
        float u_lo, u_hi, v_lo, v_hi;
        [[nodiscard]] UvBox box() const { return {u_lo, u_hi, v_lo, v_hi}; }
    };
    [[nodiscard]] static UvRecord uv_record(const UvBox &b);
    struct Beam {
        Vec3 centre;               // a ball holding its origin (a piece, or a piece's footprint) ...
        double radius;             // ... of this radius
        Vec3 axis;                 // direction cone: unit axis,
        double cos_half, sin_half; // the cosine and sine of its half-angle (slack included),
        double half;               // and the half-angle (>= pi: every direction)
        std::int64_t f0, f1;
        std::uint32_t plane;       // B's plane in planes_
        int side;                  // the side of B's plane a receiver must lie on (0: unknown)
        bool law_ok, has_ray;      // (below)
        // Where its paths' vertices lie: B's barycentrics over its origin (for one vertex: over
        // its piece), and its light-side piece (its path of splits from the whole triangle).
        UvRecord origin_uv;
        std::uint64_t piece;
        // The law at the receiver-side vertex (law_allows): the incoming directions' cone (its
        // axis and the largest chord from it), the shading normals' cone (axis, and the cosine
        // and sine of its half-angle with the residual's and the angles' slack) and the index
        // ratio eta_i / eta_t (1: reflection); law_ok false when either cone reaches 90 degrees
        // (no test).
        Vec3 in_axis, normal_axis;
        double in_chord, normal_cos, normal_sin, ratio;
        // The rays themselves, as Taylor models over the light-side piece: origin o(s, t) and
        // direction d(s, t). A point x is reached only if (x - o) x d can vanish and
        // (x - o) . d be positive: sharper than the cone, since a lens's or a curved mirror's
        // directions are correlated with their origins (has_ray: they hold).
        Tm o[3], d[3];
    };
    struct Plane {
        Vec3 p, g;   // a point and the unit normal of a receiver-side triangle's plane,
        double tol;  // the rounding tolerance of its side test
        Vec3 au, av; // the gradients of its barycentrics (u = au . (x - p) on the plane)
    };
    // Where the paths of beam b (which contains x) through x may have their vertices: boxes of
    // barycentrics on its receiver-side triangle (near) and its light-side one (far; for one
    // vertex: the whole). Where its Taylor models hold, the part of its piece whose rays may pass
    // through x is found first (the models' linear parts, clipped by their remainders); false when
    // that part is empty (no path of the beam reaches x).
    [[nodiscard]] bool path_region(const Beam &b, const Vec3 &x, UvBox &near, UvBox &far) const;
    // The fields of a beam's cheapest tests, one cache line per beam beside beams_: most beams a
    // query meets fail them, and under an area light a query meets hundreds of thousands, read
    // from memory. Measured on a glass sphere under a small sphere light (TT, 16x16): 40% of the
    // beams tested pass the cone, and 74% of those then fail the side of B's plane; each of them
    // stalled on the first load of its Beam (392 bytes) and of B's plane. In single precision,
    // rounded to wider tests (cone_record): the ball grows by the centre's rounding, the
    // half-angle by 1e-6 (the axis is normalised where it is used), and the side's tolerance by
    // the rounding of the plane's normal and offset.
    struct alignas(64) Cone {
        float centre[3];
        float radius;
        float axis[3];
        float cos_half;  // < -1: no cone test
        float g[3];      // B's plane: x . g - offset, its sign `side` (0: no side test), within side_tol
        float offset;
        float side_tol;
        float side;
    };
    [[nodiscard]] static Cone cone_record(const Beam &b, const Plane &plane);
    // A necessary condition for contains(b, x): x on the beam's side of B's plane, and within the
    // cone of its directions from the ball around its origin (contains' tests, on the wider
    // record).
    // Where it tests the cone, e and cos_x receive the unit direction from the ball's centre to
    // x and the cosine of the ball's half-angle seen from x (the law's inputs, law_allows);
    // elsewhere cos_x is set to 2.
    [[nodiscard]] static bool cone_allows(const Cone &c, const Vec3 &x, Vec3 &e, double &cos_x) {
        cos_x = 2.0;
        if (c.side != 0.0f) {
            // |x| (1e-9 + 2^-24 sqrt(3)): contains' tolerance and the rounding of g, seen from x
            const double h = x.x * c.g[0] + x.y * c.g[1] + x.z * c.g[2] - c.offset;
            const double tol = c.side_tol + 2e-7 * (std::fabs(x.x) + std::fabs(x.y) + std::fabs(x.z));
            if (c.side > 0.0f ? h < -tol : h > tol) return false;
        }
        if (!(c.cos_half >= -1.0f)) return true;
        const Vec3 to = x - Vec3{c.centre[0], c.centre[1], c.centre[2]};
        const double r = c.radius, d2 = dot(to, to);
        if (!(d2 > r * r * (1.0 + 1e-9))) return true;  // (contains: x in the ball)
        const Vec3 a{c.axis[0], c.axis[1], c.axis[2]};
        const double d = std::sqrt(d2), sin_x = r / d;
        const double cx = std::sqrt(std::max(0.0, 1.0 - sin_x * sin_x));
        const double ch = c.cos_half, sin_half = std::sqrt(std::max(0.0, 1.0 - ch * ch)), da = d * std::sqrt(dot(a, a));
        if (dot(a, to) < da * (ch * cx - sin_half * sin_x) - 1e-12 * da) return false;
        e = (1.0 / d) * to;
        cos_x = cx;
        return true;
    }
    // The law's fields of a beam (Beam's in_axis to ratio) beside cones_, in single precision
    // rounded to a wider test (law_record: the incoming chord grows by the axis' and the ratio's
    // rounding, the normals' half-angle by 1e-6), read only for the beams that pass their Cone:
    // on the glass sphere above, 80% of those then fail the law. in_chord < 0: no test.
    struct alignas(16) Law {
        float in_axis[3];
        float in_chord;
        float normal_axis[3];
        float normal_cos, normal_sin, ratio;
    };
    [[nodiscard]] static Law law_record(const Beam &b);
    // A necessary condition for the law at the receiver-side vertex (law_allows' test on the
    // record's wider fields) for the direction e from the beam's record ball and cos_x
    // (cone_allows).
    [[nodiscard]] static bool law_allows(const Law &l, const Vec3 &e, double cos_x) {
        if (!(l.in_chord >= 0.0f) || !(cos_x <= 1.0)) return true;
        const Vec3 n{l.normal_axis[0], l.normal_axis[1], l.normal_axis[2]};
        return law_test(l.ratio, l.in_chord, Vec3{l.in_axis[0], l.in_axis[1], l.in_axis[2]}, n, std::sqrt(dot(n, n)), l.normal_cos,
                        l.normal_sin, e, cos_x);
    }
    // The half-vector test of law_allows for a normals' axis of length n_len (1 but for rounding).
    [[nodiscard]] static bool law_test(double ratio, double in_chord, const Vec3 &in_axis, const Vec3 &normal_axis, double n_len,
                                       double normal_cos, double normal_sin, const Vec3 &e, double cos_x);
    // A tree node: its box in single precision, rounded outwards (half a cache line).
    struct Node {
        float lo[3], hi[3];
        std::uint32_t first = 0, count = 0;  // leaf: beams [first, first + count); inner: first = left child
        void set_box(const Box &b);
        [[nodiscard]] bool holds(const Vec3 &x) const {
            return !(x.x < lo[0] || x.x > hi[0] || x.y < lo[1] || x.y > hi[1] || x.z < lo[2] || x.z > hi[2]);
        }
    };
    [[nodiscard]] bool contains(const Beam &b, const Vec3 &x) const;
    [[nodiscard]] static bool ray_reaches(const Beam &b, const Vec3 &x);
    // The receiver-side vertex's law for unit directions within the angle of cosine cos_x of e
    // towards the receiver: false proves no path of the beam reaches it.
    [[nodiscard]] static bool law_allows(const Beam &b, const Vec3 &e, double cos_x);
    void build_tree(std::vector<Beam> &beams, std::vector<Box> &boxes);

    std::vector<Beam> beams_;
    std::vector<Cone> cones_;  // per beam (its cheapest tests' fields), in beams_' order
    std::vector<Law> laws_;    // per beam, in beams_' order
    std::vector<Node> nodes_;
    std::vector<Plane> planes_;  // per triangle of `near`
    BeamStats stats_;
    bool complete_ = true;
    bool exceeded_ = false;
};

template <class F>
std::uint64_t LightBeams::query(const Vec3 &x, F &&candidate) const {
    if (nodes_.empty()) return 0;
    std::uint32_t stack[64];
    int top = 0;
    stack[top++] = 0;
    std::uint64_t tested = 0;
    while (top > 0) {
        const Node &nd = nodes_[stack[--top]];
        if (!nd.holds(x)) continue;
        if (nd.count > 0) {
            for (std::uint32_t i = nd.first; i < nd.first + nd.count; ++i) {
                ++tested;
                Vec3 e;
                double cos_x;
                if (!cone_allows(cones_[i], x, e, cos_x) || !law_allows(laws_[i], e, cos_x) || !contains(beams_[i], x)) continue;
                UvBox near, far;
                if (path_region(beams_[i], x, near, far)) candidate(beams_[i].f0, beams_[i].f1, near, far);
            }
            continue;
        }
        stack[top++] = nd.first;  // depth <= 48 (build_tree's limit), so 64 entries suffice
        stack[top++] = nd.first + 1;
    }
    return tested;
}

}  // namespace specpoly
