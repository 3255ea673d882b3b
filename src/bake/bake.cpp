// The bake: scene + mesh -> Model. Stages: region split, assembly, eigen solve,
// Psi, interfaces, embedding. Each stage is timed for `hybridmodal info`.
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <set>

#include "bake/bake_internal.hpp"
#include "bake/modal_derivatives.hpp"
#include "hybridmodal/bake.hpp"
#include "hybridmodal/fem.hpp"

namespace hm {

int default_constrained_cap(int k, int pieces) {
    // 6 * cap ~ 0.55 k keeps boundary deviation low while leaving the region free (docs/RUNTIME.md,
    // the interface cap; measured on the hybrid bar2, 50 modes: cap 4 -> 0.49%, cap 5 -> 0.18% max
    // deviation).
    // The budget of 0.55 k rows is shared by every interface piece that constrains the region:
    // a bone that cuts through a limb touches the flesh in two pieces, and each piece gets half.
    return std::max(1, static_cast<int>(std::lround(0.55 * k / (6.0 * std::max(1, pieces)))));
}

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Local index of input node g in region R (R.nodes is sorted: bake_region builds it from an
// ordered map), or -1 when the region does not hold the node.
int32_t local_of(const RegionModel& R, int32_t g) {
    const auto it = std::lower_bound(R.nodes.begin(), R.nodes.end(), g);
    return it != R.nodes.end() && *it == g ? static_cast<int32_t>(it - R.nodes.begin()) : -1;
}

struct BakeError {
    std::string what;
};

// Assign every tet to exactly one region.
std::vector<int32_t> assign_regions(const TetMesh& mesh, const SceneDesc& scene, const std::string& src) {
    const size_t nt = mesh.tets.size();
    std::vector<int32_t> reg(nt, -1);
    for (size_t r = 0; r < scene.regions.size(); ++r) {
        const auto& sel = scene.regions[r].select;
        if (sel.type == RegionSelect::Type::Rest) continue;
        for (size_t e = 0; e < nt; ++e) {
            bool take = false;
            if (sel.type == RegionSelect::Type::Attribute) {
                take = mesh.tet_attribute.size() == nt && mesh.tet_attribute[e] == sel.attribute;
            } else {
                Eigen::Vector3d c = Eigen::Vector3d::Zero();
                for (int a = 0; a < 4; ++a) c += mesh.nodes[mesh.tets[e][a]];
                take = sel.box.contains(c / 4.0);
            }
            if (!take) continue;
            if (reg[e] >= 0)
                throw BakeError{src + ": tet " + std::to_string(e) + " is selected by both region '" +
                                scene.regions[reg[e]].name + "' and region '" + scene.regions[r].name + "'"};
            reg[e] = static_cast<int32_t>(r);
        }
    }
    // "rest" regions, in scene order, take what no earlier region took.
    for (size_t r = 0; r < scene.regions.size(); ++r) {
        if (scene.regions[r].select.type != RegionSelect::Type::Rest) continue;
        for (size_t e = 0; e < nt; ++e)
            if (reg[e] < 0) reg[e] = static_cast<int32_t>(r);
    }
    for (size_t e = 0; e < nt; ++e)
        if (reg[e] < 0) throw BakeError{src + ": tet " + std::to_string(e) + " is in no region (add a region with \"select\": \"rest\")"};
    return reg;
}

// The rigid regions next to every node, for the attachment modes: one pass over the tets
// instead of one per (deformable region, rigid region) pair.
struct RigidNeighbours {
    std::vector<std::vector<int32_t>> of_node;  ///< per input node: the rigid regions whose tets hold it
    /// per scene region (rigid ones only): the mean of its tets' corners [m], each corner counted
    /// once per tet that holds it, summed in tet order
    std::vector<Eigen::Vector3d> center;
};

RigidNeighbours rigid_neighbours(const Model& model, const SceneDesc& scene) {
    RigidNeighbours nb;
    nb.of_node.resize(model.rest_positions.size());
    nb.center.assign(scene.regions.size(), Eigen::Vector3d::Zero());
    std::vector<int> corners(scene.regions.size(), 0);
    for (size_t e = 0; e < model.tets.size(); ++e) {
        const int32_t r = model.tet_region[e];
        if (scene.regions[r].kind != RegionKind::Rigid) continue;
        for (int a = 0; a < 4; ++a) {
            const int32_t g = model.tets[e][a];
            auto& list = nb.of_node[g];
            if (std::find(list.begin(), list.end(), r) == list.end()) list.push_back(r);
            nb.center[r] += model.rest_positions[g];
            ++corners[r];
        }
    }
    for (size_t r = 0; r < scene.regions.size(); ++r) nb.center[r] /= std::max(1, corners[r]);
    return nb;
}

void bake_region(const Model& model, RegionModel& R, const SceneDesc& scene, const RegionDesc& desc,
                 const RigidNeighbours& rigid_nb, const std::vector<uint8_t>& anchored_global, bool lumped,
                 BakeInfo& info, double& t_asm, double& t_eig, double& t_psi, double& t_md, int& md_columns) {
    const std::string where = "region '" + R.name + "'";
    // Local sub-mesh.
    std::map<int32_t, int32_t> g2l;
    for (int32_t e : R.tets)
        for (int a = 0; a < 4; ++a) g2l.emplace(model.tets[e][a], 0);
    R.nodes.clear();
    for (auto& [g, l] : g2l) {
        l = static_cast<int32_t>(R.nodes.size());
        R.nodes.push_back(g);
    }
    const int n = R.local_nodes();
    std::vector<Eigen::Vector3d> X(n);
    std::vector<std::array<int32_t, 4>> lt(R.tets.size());
    R.anchored.assign(n, 0);
    for (int i = 0; i < n; ++i) {
        X[i] = model.rest_positions[R.nodes[i]];
        R.anchored[i] = anchored_global[R.nodes[i]];
    }
    for (size_t e = 0; e < R.tets.size(); ++e)
        for (int a = 0; a < 4; ++a) lt[e][a] = g2l.at(model.tets[R.tets[e]][a]);
    const bool rigid = R.kind == RegionKind::Rigid;

    auto t0 = Clock::now();
    const std::vector<double> E(lt.size(), rigid ? 0.0 : R.material.E), nu(lt.size(), R.material.nu),
        rho(lt.size(), R.material.rho);
    const fem::Assembly A = fem::assemble(X, lt, E, nu, rho, lumped);
    R.node_mass = A.lumped;
    t_asm += seconds_since(t0);

    // Rigid modes per connected piece, compatible with the anchors.
    t0 = Clock::now();
    int ncomp = 1;
    const std::vector<int> comp = baking::components(n, lt, &ncomp);
    if (ncomp > 1 && !rigid)
        info.warnings.push_back(where + ": " + std::to_string(ncomp) + " disconnected pieces (each gets its own rigid modes)");
    std::vector<Eigen::MatrixXd> rphi, rrot;
    std::vector<int> rcomp;  // component of each rigid column
    int rcols = 0;
    for (int c = 0; c < (rigid ? 1 : ncomp); ++c) {
        std::vector<int> subset;
        for (int i = 0; i < n; ++i)
            if (rigid || comp[i] == c) subset.push_back(i);
        auto rm = baking::rigid_modes(X, A.Ms, subset, R.anchored);
        if (rigid) {
            R.mass = rm.mass;
            R.center_of_mass = rm.com;
            R.inertia = rm.inertia;
        }
        rcols += static_cast<int>(rm.phi.cols());
        for (int j = 0; j < rm.phi.cols(); ++j) rcomp.push_back(rigid ? 0 : c);
        rphi.push_back(std::move(rm.phi));
        rrot.push_back(std::move(rm.rot));
    }
    Eigen::MatrixXd rigidPhi(3 * n, rcols), rigidRot(3, rcols);
    for (size_t j = 0, col = 0; j < rphi.size(); ++j) {
        rigidPhi.middleCols(col, rphi[j].cols()) = rphi[j];
        rigidRot.middleCols(col, rphi[j].cols()) = rrot[j];
        col += rphi[j].cols();
    }
    if (!rigid) {
        Eigen::VectorXd mm = A.lumped;
        R.mass = mm.sum();
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (int i = 0; i < n; ++i) c += mm[i] * X[i];
        R.center_of_mass = c / R.mass;
    }

    if (rigid) {
        R.phi = rigidPhi;
        R.psi.setZero(3 * n, rcols);
        if (rcols > 0)  // a fully anchored block has no columns (and no data to take rows of)
            for (int i = 0; i < n; ++i) R.psi.middleRows<3>(3 * i) = rigidRot;
        R.eigenvalues = Eigen::VectorXd::Zero(rcols);
        R.rigid_modes = rcols;
        t_eig += seconds_since(t0);
        return;
    }
    // Free DOFs (anchored nodes removed: Dirichlet).
    std::vector<int> free_dofs;
    for (int i = 0; i < n; ++i)
        if (!R.anchored[i])
            for (int c = 0; c < 3; ++c) free_dofs.push_back(3 * i + c);
    const int nf = static_cast<int>(free_dofs.size());
    const int k = desc.all_modes ? nf : desc.modes;
    if (k > nf)
        throw BakeError{where + ": " + std::to_string(k) + " modes asked but the region has only " + std::to_string(nf) + " free DOFs"};
    if (k < rcols)
        throw BakeError{where + ": " + std::to_string(k) + " modes asked but the region has " + std::to_string(rcols) +
                        " rigid-body modes; keep at least that many"};
    std::vector<Eigen::Triplet<double>> sel;
    for (int j = 0; j < nf; ++j) sel.emplace_back(free_dofs[j], j, 1.0);
    Eigen::SparseMatrix<double> S(3 * n, nf);
    S.setFromTriplets(sel.begin(), sel.end());
    const Eigen::SparseMatrix<double> Kf = S.transpose() * A.K * S;
    const Eigen::SparseMatrix<double> Mf = S.transpose() * A.M * S;
    const Eigen::MatrixXd Rf = S.transpose() * rigidPhi;
    auto em = baking::elastic_modes(Kf, Mf, Rf, k - rcols, desc.all_modes);
    if (!em) throw BakeError{where + ": " + em.message()};
    Eigen::MatrixXd elastic = S * em->phi;
    Eigen::VectorXd lambda = em->lambda;
    // Attachment modes: the static shapes of this region following each rigid region it
    // touches (attachment_modes.cpp). Skipped with "all" modes (nothing to add).
    if (scene.attachment_modes && !desc.all_modes && lambda.size() > 0) {
        // this region's nodes held by each rigid region (ascending), rigid regions in scene order
        std::vector<std::vector<int>> shared_local(scene.regions.size());
        for (int i = 0; i < n; ++i)
            for (int32_t r2 : rigid_nb.of_node[R.nodes[i]]) shared_local[r2].push_back(i);
        std::vector<std::vector<int>> nb_nodes;
        std::vector<Eigen::Vector3d> centers;
        for (size_t r2 = 0; r2 < scene.regions.size(); ++r2) {
            if (shared_local[r2].empty()) continue;
            nb_nodes.push_back(std::move(shared_local[r2]));
            centers.push_back(rigid_nb.center[r2]);
        }
        if (!nb_nodes.empty() && k + 6 * static_cast<int>(nb_nodes.size()) <= nf) {
            const Eigen::MatrixXd U = baking::attachment_shapes(A.K, A.M, X, lt, R.anchored, nb_nodes, centers, 1e-8 * lambda[0]);
            if (U.cols() > 0) {
                auto en = baking::enrich_modes(A.K, A.M, rigidPhi, elastic, U);
                if (!en) throw BakeError{where + ": " + en.message()};
                elastic = std::move(en->phi);
                lambda = std::move(en->lambda);
            }
        }
    }
    // Modal derivatives (modal_derivatives.cpp) of the first md vibration modes (not the
    // attachment-enriched columns): appended, then the whole elastic span re-diagonalised.
    // Default (-1): 0, or with the scene's deformation "nonlinear" 9, capped so the basis fits the
    // free DOFs. Skipped with "all" modes (nothing to add).
    const int nvib = static_cast<int>(em->phi.cols());
    const int64_t base = rcols + static_cast<int64_t>(lambda.size());
    auto fits = [&](int64_t m) { return base + m * (m + 1) / 2 <= nf; };
    int md = desc.modal_derivatives;
    if (md < 0) {
        md = scene.simulation.nonlinear && !desc.all_modes ? std::min(9, nvib) : 0;
        while (md > 0 && !fits(md)) --md;
    } else if (desc.all_modes) {
        md = 0;
    } else if (md > nvib) {
        throw BakeError{where + ": modal_derivatives " + std::to_string(md) + " asked but the region keeps only " +
                        std::to_string(nvib) + " vibration modes (modes " + std::to_string(k) + ", " +
                        std::to_string(rcols) + " of them rigid)"};
    } else if (!fits(md)) {
        throw BakeError{where + ": modal_derivatives " + std::to_string(md) + " would add " +
                        std::to_string(int64_t(md) * (md + 1) / 2) + " vectors to " + std::to_string(base) +
                        " but the region has only " + std::to_string(nf) + " free DOFs"};
    }
    if (md > 0) {
        const auto t_md0 = Clock::now();
        auto D = baking::modal_derivatives(A.K, A.M, rigidPhi, X, lt, R.material.E, R.material.nu, R.anchored,
                                           S * em->phi.leftCols(md), em->lambda[0]);
        if (!D) throw BakeError{where + ": " + D.message()};
        int dropped = 0;
        auto en = baking::append_and_rediagonalise(A.K, A.M, rigidPhi, elastic, *D, &dropped);
        if (!en) throw BakeError{where + ": " + en.message()};
        elastic = std::move(en->phi);
        lambda = std::move(en->lambda);
        if (dropped > 0)
            info.warnings.push_back(where + ": " + std::to_string(dropped) + " of " + std::to_string(D->cols()) +
                                    " modal derivatives dropped (numerically in the span of the others)");
        md_columns += static_cast<int>(D->cols()) - dropped;
        t_md += seconds_since(t_md0);
    }
    const int kt = rcols + static_cast<int>(lambda.size());
    R.phi.setZero(3 * n, kt);
    R.phi.leftCols(rcols) = rigidPhi;
    R.phi.rightCols(kt - rcols) = elastic;
    R.eigenvalues.setZero(kt);
    R.eigenvalues.tail(kt - rcols) = lambda;
    R.rigid_modes = rcols;
    for (int j = rcols; j < kt; ++j)
        if (!(R.eigenvalues[j] > 0))
            throw BakeError{where + ": non-positive elastic eigenvalue " + std::to_string(R.eigenvalues[j]) + " (mechanism?)"};
    t_eig += seconds_since(t0);

    // Psi: node-averaged 1/2 curl of each mode; rigid columns use their exact rotation.
    t0 = Clock::now();
    const Eigen::SparseMatrix<double> C = fem::rotation_operator(X, lt);
    R.psi = C * R.phi;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < rcols; ++j) R.psi.block(3 * i, j, 3, 1) = comp[i] == rcomp[j] ? Eigen::Vector3d(rigidRot.col(j)) : Eigen::Vector3d::Zero();
    t_psi += seconds_since(t0);
}

Model bake_impl(const TetMesh& mesh, const SurfaceMesh* surface, const SceneDesc& scene, const BakeOptions& opt) {
    const auto t_start = Clock::now();
    const std::string src = scene.path.empty() ? std::string("scene") : scene.path;
    auto progress = [&](const std::string& s, double f) {
        if (opt.progress) opt.progress(s, f);
    };
    MeshReport rep;
    if (auto st = validate_tet_mesh(mesh, &rep); !st) throw BakeError{st.message()};
    if (scene.regions.empty()) throw BakeError{src + ": no regions"};
    for (const auto& r : scene.regions) {
        if (!scene.materials.count(r.material))
            throw BakeError{src + ": region '" + r.name + "': unknown material '" + r.material + "'"};
        const auto& m = scene.materials.at(r.material);
        if (!(m.rho > 0) || (r.kind == RegionKind::Deformable && (!(m.E > 0) || !(m.nu >= 0 && m.nu < 0.5))))
            throw BakeError{src + ": region '" + r.name + "': invalid material '" + r.material + "'"};
        if (r.kind == RegionKind::Deformable && !r.all_modes && r.modes <= 0)
            throw BakeError{src + ": region '" + r.name + "': modes must be positive"};
        if (r.kind == RegionKind::Deformable && r.modal_derivatives < -1)
            throw BakeError{src + ": region '" + r.name + "': modal_derivatives must be >= 0 (or -1, the default), got " +
                            std::to_string(r.modal_derivatives)};
    }
    Model model;
    model.rest_positions = mesh.nodes;
    model.tets = mesh.tets;
    model.info.lumped_mass = scene.lumped_mass;
    model.info.max_constrained_nodes = scene.max_constrained_nodes;
    model.info.mesh_source = mesh.source;
    model.info.warnings = rep.warnings;

    progress("regions", 0.0);
    auto t0 = Clock::now();
    model.tet_region = assign_regions(mesh, scene, src);
    std::vector<uint8_t> anchored(mesh.nodes.size(), 0);
    for (const auto& b : scene.anchors)
        for (size_t i = 0; i < mesh.nodes.size(); ++i)
            if (b.contains(mesh.nodes[i])) anchored[i] = 1;
    model.regions.resize(scene.regions.size());
    for (size_t r = 0; r < scene.regions.size(); ++r) {
        auto& R = model.regions[r];
        R.name = scene.regions[r].name;
        R.kind = scene.regions[r].kind;
        R.material_name = scene.regions[r].material;
        R.material = scene.materials.at(R.material_name);
    }
    for (size_t e = 0; e < mesh.tets.size(); ++e) model.regions[model.tet_region[e]].tets.push_back(static_cast<int32_t>(e));
    for (const auto& R : model.regions)
        if (R.tets.empty()) throw BakeError{src + ": region '" + R.name + "' selects no tets"};
    const double t_regions = seconds_since(t0);

    double t_asm = 0, t_eig = 0, t_psi = 0, t_md = 0;
    int md_columns = 0;  // modal derivatives kept, all regions
    const RigidNeighbours rigid_nb = rigid_neighbours(model, scene);
    for (size_t r = 0; r < model.regions.size(); ++r) {
        progress("region " + model.regions[r].name, static_cast<double>(r) / model.regions.size());
        bake_region(model, model.regions[r], scene, scene.regions[r], rigid_nb, anchored, scene.lumped_mass,
                    model.info, t_asm, t_eig, t_psi, t_md, md_columns);
    }

    // Interfaces: every pair of regions that shares nodes.
    progress("interfaces", 0.9);
    t0 = Clock::now();
    {
        std::vector<std::vector<int>> regions_of(mesh.nodes.size());
        for (size_t r = 0; r < model.regions.size(); ++r)
            for (int32_t g : model.regions[r].nodes) regions_of[g].push_back(static_cast<int>(r));
        std::map<std::pair<int, int>, std::vector<int32_t>> shared;
        std::vector<std::vector<int>> comp(model.regions.size());  // connected piece of each local node
        for (size_t r = 0; r < model.regions.size(); ++r) {
            const auto& R = model.regions[r];
            std::vector<std::array<int32_t, 4>> lt;
            for (int32_t e : R.tets) {
                std::array<int32_t, 4> t{};
                for (int a = 0; a < 4; ++a)
                    t[a] = local_of(R, model.tets[e][a]);
                lt.push_back(t);
            }
            comp[r] = baking::components(R.local_nodes(), lt, nullptr);
        }
        for (size_t g = 0; g < mesh.nodes.size(); ++g)
            for (size_t i = 0; i < regions_of[g].size(); ++i)
                for (size_t j = i + 1; j < regions_of[g].size(); ++j)
                    shared[{regions_of[g][i], regions_of[g][j]}].push_back(static_cast<int32_t>(g));
        // Interface pieces (pieces of region a x pieces of region b) that constrain each
        // deformable region: they share its row budget (default_constrained_cap).
        auto piece_key = [&](int ra, int rb, int32_t g) {
            const auto& A = model.regions[ra];
            const auto& B = model.regions[rb];
            return std::pair<int, int>{comp[ra][local_of(A, g)], comp[rb][local_of(B, g)]};
        };
        std::vector<int> pieces_of_region(model.regions.size(), 0);
        for (const auto& [pair, nodes] : shared) {
            std::set<std::pair<int, int>> keys;
            for (int32_t g : nodes)
                if (!anchored[g]) keys.insert(piece_key(pair.first, pair.second, g));
            pieces_of_region[pair.first] += static_cast<int>(keys.size());
            pieces_of_region[pair.second] += static_cast<int>(keys.size());
        }
        for (auto& [pair, nodes] : shared) {
            InterfaceModel I;
            I.region_a = pair.first;
            I.region_b = pair.second;
            I.nodes = nodes;
            const auto& A = model.regions[I.region_a];
            const auto& B = model.regions[I.region_b];
            for (int32_t g : nodes) {
                I.local_a.push_back(local_of(A, g));
                I.local_b.push_back(local_of(B, g));
            }
            // Default cap: the tightest of the deformable sides' budgets (rigid/rigid: 1 node).
            int cap = scene.max_constrained_nodes;
            if (cap < 0) {
                cap = 1 << 30;
                for (int r : {I.region_a, I.region_b})
                    if (model.regions[r].kind == RegionKind::Deformable)
                        cap = std::min(cap, default_constrained_cap(model.regions[r].modes(), pieces_of_region[r]));
                if (cap == (1 << 30)) cap = default_constrained_cap(6);
            }
            // The cap applies per connected piece of the interface (pieces of region a x pieces
            // of region b), so that every piece of a split region is tied to its neighbour.
            std::map<std::pair<int, int>, std::vector<int32_t>> pieces;
            for (size_t j = 0; j < nodes.size(); ++j)
                if (!anchored[nodes[j]])
                    pieces[{comp[I.region_a][I.local_a[j]], comp[I.region_b][I.local_b[j]]}].push_back(nodes[j]);
            for (const auto& [key, cand] : pieces) {
                const auto chosen = baking::spread_subset(mesh.nodes, cand, cap);
                for (int32_t g : chosen)
                    I.constrained.push_back(static_cast<int32_t>(std::find(nodes.begin(), nodes.end(), g) - nodes.begin()));
            }
            std::sort(I.constrained.begin(), I.constrained.end());
            model.interfaces.push_back(std::move(I));
        }
    }
    const double t_iface = seconds_since(t0);

    // Render mesh + embedding.
    progress("embedding", 0.95);
    t0 = Clock::now();
    if (surface) {
        model.render.from_tet_boundary = false;
        model.info.surface_source = surface->source;
        model.render.rest = surface->vertices;
        model.render.triangles = surface->triangles;
        const auto emb = baking::embed_points(mesh.nodes, mesh.tets, surface->vertices);
        model.render.embedding.resize(emb.size());
        model.render.node_of_vertex.assign(emb.size(), -1);
        double maxd = 0;
        for (size_t v = 0; v < emb.size(); ++v) {
            auto& ev = model.render.embedding[v];
            ev.tet = emb[v].tet;
            ev.region = model.tet_region[ev.tet];
            ev.distance = emb[v].distance;
            maxd = std::max(maxd, ev.distance);
            const auto& R = model.regions[ev.region];
            for (int j = 0; j < 4; ++j) {
                const int32_t g = mesh.tets[ev.tet][j];
                ev.copy[j] = local_of(R, g);  // made global after finalize() knows copy offsets
                ev.weight[j] = emb[v].bary[j];
            }
        }
        if (maxd > 0) model.info.warnings.push_back("surface: max distance of a vertex outside the tet mesh " + std::to_string(maxd) + " m");
    } else {
        model.render.from_tet_boundary = true;
        const auto faces = boundary_faces(mesh);
        std::vector<int32_t> vmap(mesh.nodes.size(), -1);
        for (const auto& f : faces) {
            std::array<int32_t, 3> t{};
            for (int a = 0; a < 3; ++a) {
                if (vmap[f[a]] < 0) {
                    vmap[f[a]] = static_cast<int32_t>(model.render.rest.size());
                    model.render.rest.push_back(mesh.nodes[f[a]]);
                    model.render.node_of_vertex.push_back(f[a]);
                }
                t[a] = vmap[f[a]];
            }
            model.render.triangles.push_back(t);
        }
        model.render.embedding.resize(model.render.rest.size());
    }
    const double t_embed = seconds_since(t0);

    // Derive offsets, then fix up render copies (local -> global copy index).
    {
        // finalize() checks render copies against total copies; compute offsets first.
        int coff = 0;
        for (auto& R : model.regions) R.copy_offset = coff, coff += R.local_nodes();
        if (surface) {
            for (auto& ev : model.render.embedding)
                for (int j = 0; j < 4; ++j) ev.copy[j] += model.regions[ev.region].copy_offset;
        } else {
            for (size_t v = 0; v < model.render.rest.size(); ++v) {
                const int32_t g = model.render.node_of_vertex[v];
                auto& ev = model.render.embedding[v];
                // the node's copies (interface node: mean of copies), up to 4
                std::vector<std::pair<int, int>> copies;
                for (size_t r = 0; r < model.regions.size(); ++r) {
                    if (const int32_t l = local_of(model.regions[r], g); l >= 0) copies.emplace_back(static_cast<int>(r), l);
                }
                const int c = std::min<int>(4, static_cast<int>(copies.size()));
                ev.region = copies[0].first;
                for (int j = 0; j < 4; ++j) {
                    const auto [r, l] = copies[std::min(j, c - 1)];
                    ev.copy[j] = model.regions[r].copy_offset + l;
                    ev.weight[j] = j < c ? 1.0 / c : 0.0;
                }
            }
        }
    }
    if (auto st = model.finalize(); !st) throw BakeError{st.message()};
    const int free = model.free_dofs();
    if (model.boundary_rank > 0 && free < 6)
        model.info.warnings.push_back("boundary constraints leave only " + std::to_string(free) +
                                      " free reduced DOFs: lower interface.max_constrained_nodes or keep more modes");
    model.info.stage_seconds = {{"regions", t_regions}, {"assembly", t_asm}, {"eigensolve", t_eig},
                                {"psi", t_psi},         {"interfaces", t_iface}, {"embedding", t_embed}};
    // Only when some region has them (models without keep their stage list); part of "eigensolve".
    if (md_columns > 0) model.info.stage_seconds.emplace_back("modal_derivatives", t_md);
    model.info.total_seconds = seconds_since(t_start);
    progress("done", 1.0);
    return model;
}

}  // namespace

Result<Model> bake(const TetMesh& mesh, const SurfaceMesh* surface, const SceneDesc& scene, const BakeOptions& options) {
    try {
        return bake_impl(mesh, surface, scene, options);
    } catch (const BakeError& e) {
        return Result<Model>::failure(e.what);
    } catch (const std::exception& e) {
        return Result<Model>::failure(std::string("bake failed: ") + e.what());
    }
}

Result<Model> bake_scene(const SceneDesc& scene, const BakeOptions& options) {
    MeshReport rep;
    auto mesh = read_tet_mesh(scene.mesh, &rep);
    if (!mesh) return mesh.status();
    std::optional<SurfaceMesh> surf;
    if (!scene.surface.empty()) {
        auto s = read_surface(scene.surface, SurfaceReadOptions{scene.surface_weld});
        if (!s) return s.status();
        surf = std::move(s.value());
    }
    return bake(*mesh, surf ? &*surf : nullptr, scene, options);
}

}  // namespace hm
