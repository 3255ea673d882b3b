// Orient actions in the full-space reference (see reference_drive.hpp).
#include "evaluation/reference_drive.hpp"

#include <Eigen/Geometry>
#include <set>

namespace hm::eval {
namespace {

Eigen::Matrix3d rotation(const Eigen::Vector3d& w) {
    const double a = w.norm();
    return a > 0 ? Eigen::AngleAxisd(a, w / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

}  // namespace

std::vector<RigidDrive> rigid_drives(const SceneDesc& scene, const TetMesh& mesh, const std::vector<int32_t>& tet_region,
                                     const reference::CorotationalFem& ref, std::vector<int>& skipped) {
    std::vector<RigidDrive> out;
    skipped.clear();
    bool any_anchor = false;
    for (auto a : ref.anchored()) any_anchor = any_anchor || a;
    for (size_t ai = 0; ai < scene.actions.size(); ++ai) {
        const ActionDesc& act = scene.actions[ai];
        if (act.type != ActionDesc::Type::Orient) continue;
        int region = -1;
        for (size_t r = 0; r < scene.regions.size(); ++r)
            if (scene.regions[r].name == act.region) region = static_cast<int>(r);
        if (!any_anchor || region < 0 || scene.regions[static_cast<size_t>(region)].kind != RegionKind::Rigid) {
            skipped.push_back(static_cast<int>(ai));
            continue;
        }
        std::set<int> nodes;
        for (size_t t = 0; t < mesh.tets.size() && t < tet_region.size(); ++t)
            if (tet_region[t] == region)
                for (int v : mesh.tets[t]) nodes.insert(v);
        RigidDrive d;
        d.action = &act;
        double m = 0;
        bool anchored = false;
        for (int v : nodes) {
            anchored = anchored || (!ref.anchored().empty() && ref.anchored()[static_cast<size_t>(v)]);
            d.nodes.push_back(v);
            d.mass.push_back(ref.lumped_mass()[v]);
            d.rest.push_back(mesh.nodes[static_cast<size_t>(v)]);
            d.c0 += d.mass.back() * d.rest.back();
            m += d.mass.back();
        }
        if (anchored || !(m > 0)) {
            skipped.push_back(static_cast<int>(ai));
            continue;
        }
        d.c0 /= m;
        out.push_back(std::move(d));
    }
    return out;
}

void apply_rigid_drives(reference::CorotationalFem& ref, const std::vector<RigidDrive>& drives, double t0, double t1) {
    if (drives.empty()) return;
    Eigen::VectorXd x = ref.positions(), v = ref.velocity();
    for (const auto& d : drives) {
        const Eigen::Matrix3d R0 = rotation(eval_keys(d.action->keys, t0)), R1 = rotation(eval_keys(d.action->keys, t1));
        const Eigen::AngleAxisd turn(R1 * R0.transpose());
        const Eigen::Vector3d omega = t1 > t0 ? Eigen::Vector3d(turn.angle() * turn.axis() / (t1 - t0)) : Eigen::Vector3d::Zero();
        double m = 0;
        Eigen::Vector3d c = Eigen::Vector3d::Zero(), V = Eigen::Vector3d::Zero();
        for (size_t j = 0; j < d.nodes.size(); ++j) {
            const int i = d.nodes[j];
            c += d.mass[j] * x.segment<3>(3 * i);
            V += d.mass[j] * v.segment<3>(3 * i);
            m += d.mass[j];
        }
        c /= m, V /= m;
        Eigen::Vector3d c0 = d.c0;
        if (d.pivot >= 0) {
            c = x.segment<3>(3 * d.pivot), V = v.segment<3>(3 * d.pivot);
            for (size_t j = 0; j < d.nodes.size(); ++j)
                if (d.nodes[j] == d.pivot) c0 = d.rest[j];
        }
        for (size_t j = 0; j < d.nodes.size(); ++j) {
            const int i = d.nodes[j];
            const Eigen::Vector3d xi = c + R1 * (d.rest[j] - c0);
            x.segment<3>(3 * i) = xi;
            v.segment<3>(3 * i) = V + omega.cross(xi - c);
        }
    }
    ref.set_state(x, v);
}

}  // namespace hm::eval
