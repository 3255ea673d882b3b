// A scene's soft drag is a spring in both runs of a comparison (run_reduced, run_reference;
// tradeoff / autobake / atlas): a free box hung by a soft drag on the node above its centre of
// mass settles with that node below the target by the stretch M g / k (the spring carries the
// whole weight; k [N/m] the drag's stiffness), in the reduced run and in the reference. Before,
// the reference ran soft drags as hard constraints and its node stayed on the target.
// Measured: both 0.01962 m below (reduced 6e-5 relative off, reference 1e-14).
#include <doctest/doctest.h>

#include "hybridmodal/evaluation.hpp"
#include "test_util.hpp"

using namespace hm;
using namespace hm::eval;

TEST_CASE("evaluation: a soft drag is the same spring in the reference as in the reduced run (stretch M g / k)") {
    // Box 0.2 x 0.1 x 0.1 m (M = 2 kg), E 1e5 Pa, rho 1000, 12 modes, alpha 4 /s, dt 0.02 s,
    // hung by its top-centre node (0.1, 0.1, 0.05), straight above the centre of mass.
    const TetMesh mesh = hmtest::box_mesh(4, 2, 2, 0.2, 0.1, 0.1);
    SceneDesc s = hmtest::one_region_scene(1e5, 0.3, 1000, 12);
    s.simulation.dt = 0.02;
    s.simulation.alpha = 4.0;
    const Eigen::Vector3d top(0.1, 0.1, 0.05);
    const double k = 1e3;
    ActionDesc drag;
    drag.type = ActionDesc::Type::Drag;
    drag.near = top;
    drag.keys = {{0.0, top.x(), top.y(), top.z()}};
    drag.soft = true;
    drag.stiffness = k;
    s.actions.push_back(drag);
    const SceneCase c = SceneCase::from_memory(s, mesh, "hung_box");
    int node = -1;
    for (size_t i = 0; i < mesh.nodes.size(); ++i)
        if ((mesh.nodes[i] - top).norm() < 1e-12) node = static_cast<int>(i);
    REQUIRE(node >= 0);

    auto model = bake_case(c, Knobs{}, nullptr);
    REQUIRE_MESSAGE(model.is_ok(), model.message());
    const double M = (*model)->frame_mass;
    CHECK(M == doctest::Approx(2.0).epsilon(1e-9));
    const Eigen::Vector3d expect = M * s.simulation.gravity / k;  // node - target at rest [m]
    const int frames = 1000;                                       // 20 s
    RunOptions o;
    o.frames = frames;
    auto red = run_reduced(c, *model, Knobs{}, o);
    REQUIRE_MESSAGE(red.is_ok(), red.message());
    REQUIRE(red->finite);
    ReferenceOptions ro;
    ro.frames = frames;
    auto ref = run_reference(c, (*model)->tet_region, ro);
    REQUIRE_MESSAGE(ref.is_ok(), ref.message());
    REQUIRE(ref->finite);
    CHECK(ref->drags == 0);       // no hard drag ...
    CHECK(ref->soft_drags == 1);  // ... but a spring
    const Eigen::Vector3d miss_red = red->nodes.back()[static_cast<size_t>(node)] - top;
    const Eigen::Vector3d miss_ref = ref->nodes.back()[static_cast<size_t>(node)] - top;
    MESSAGE("M g / k = " << expect.transpose() << " m; reduced node - target " << miss_red.transpose()
                         << "; reference " << miss_ref.transpose());
    CHECK((miss_ref - expect).norm() < 1e-4 * expect.norm());
    CHECK((miss_red - expect).norm() < 1e-3 * expect.norm());  // the runtime's stiffness is N/m too
    CHECK((miss_red - miss_ref).norm() < 1e-3 * expect.norm());
}
