// bench_bake — per-stage bake times (median of N bakes) for the paper's models,
// and the same generalised eigenproblems solved by scipy's eigsh for comparison.
//
//   bench_bake                              the default set (bar1, bar2, gargoyle, armadillo, dragon)
//   bench_bake --mesh PATH --modes K        any mesh (TetGen .node / Gmsh .msh)
//   bench_bake --dump-matrices DIR          also write K, M (Matrix Market) of armadillo and bar2
//                                           (of --mesh if given) and time scipy eigsh on them
//   options: --repeat N (3), --json OUT, --hires, --no-scipy, --python EXE, --script PATH
//
// Every model: one deformable region, E 1e6 Pa, nu 0.45, rho 1000, free-floating
// (no anchors: the six rigid modes are part of the basis), consistent mass.
// The render mesh is the tet-mesh boundary; with --hires it is X_hires.obj
// when that exists next to the mesh (armadillo, bunny, spot), which the
// embedding stage then embeds in the tets.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <time.h>

#include <nlohmann/json.hpp>

#include "hybridmodal/bake.hpp"
#include "hybridmodal/fem.hpp"
#include "hybridmodal/mesh.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Case {
    std::string name;
    std::string mesh;  // path
    int modes = 0;
    bool dump = false;  // write K, M for scipy
};

// Process CPU time [s] (the bake is single-threaded; robust against other load on the machine).
double process_cpu_s() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string fmt(double x, int prec = 3) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", prec, x);
    return buf;
}

hm::SceneDesc make_scene(int modes) {
    hm::SceneDesc s;
    s.materials["soft"] = hm::Material{1e6, 0.45, 1000};
    hm::RegionDesc r;
    r.name = "body";
    r.kind = hm::RegionKind::Deformable;
    r.material = "soft";
    r.modes = modes;
    r.select.type = hm::RegionSelect::Type::Rest;
    s.regions.push_back(r);
    return s;
}

std::string surface_for(const std::string& mesh_path) {
    const fs::path p(mesh_path);
    const fs::path hires = p.parent_path() / (p.stem().string() + "_hires.obj");
    return fs::exists(hires) ? hires.string() : std::string();
}

// Matrix Market, symmetric, lower triangle (what scipy.io.mmread expects).
bool write_mm_symmetric(const Eigen::SparseMatrix<double>& A, const std::string& path) {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return false;
    long nnz = 0;
    for (int k = 0; k < A.outerSize(); ++k)
        for (Eigen::SparseMatrix<double>::InnerIterator it(A, k); it; ++it)
            if (it.row() >= it.col()) ++nnz;
    std::fprintf(f, "%%%%MatrixMarket matrix coordinate real symmetric\n");
    std::fprintf(f, "%% written by hybridmodal bench_bake\n");
    std::fprintf(f, "%ld %ld %ld\n", static_cast<long>(A.rows()), static_cast<long>(A.cols()), nnz);
    for (int k = 0; k < A.outerSize(); ++k)
        for (Eigen::SparseMatrix<double>::InnerIterator it(A, k); it; ++it)
            if (it.row() >= it.col())
                std::fprintf(f, "%ld %ld %.17g\n", static_cast<long>(it.row()) + 1, static_cast<long>(it.col()) + 1,
                             it.value());
    return std::fclose(f) == 0;
}

struct Row {
    std::string name;
    int tets = 0, nodes = 0, dofs = 0, modes = 0, render_vertices = 0;
    bool hires = false;
    std::vector<std::string> stage_names;
    std::map<std::string, std::vector<double>> stage_runs;
    std::vector<double> total_runs, cpu_runs;
    Eigen::VectorXd eigenvalues;
    std::optional<double> scipy_median;
    double scipy_cpu = 0;
    std::vector<double> scipy_runs;
    double scipy_max_rel_diff = -1;  // elastic eigenvalues vs ours
};

}  // namespace

int main(int argc, char** argv) {
    std::string mesh_arg, json_out, dump_dir, python = "/usr/bin/python3";
    std::string script = std::string(HM_SCRIPTS_DIR) + "/bench_scipy_eigsh.py";
    int modes_arg = 0, repeat = 3;
    bool use_surface = false, use_scipy = true;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::cerr << "bench_bake: " << a << " needs a value\n";
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--mesh") mesh_arg = next();
        else if (a == "--modes") modes_arg = std::atoi(next().c_str());
        else if (a == "--json") json_out = next();
        else if (a == "--dump-matrices") dump_dir = next();
        else if (a == "--repeat") repeat = std::max(1, std::atoi(next().c_str()));
        else if (a == "--hires") use_surface = true;
        else if (a == "--no-surface") use_surface = false;
        else if (a == "--no-scipy") use_scipy = false;
        else if (a == "--python") python = next();
        else if (a == "--script") script = next();
        else if (a == "--help" || a == "-h") {
            std::cout << "usage: bench_bake [--mesh PATH --modes K] [--repeat N] [--json OUT]\n"
                         "                  [--dump-matrices DIR [--no-scipy] [--python EXE] [--script PATH]]\n"
                         "                  [--hires]\n";
            return 0;
        } else {
            std::cerr << "bench_bake: unknown option " << a << "\n";
            return 2;
        }
    }

    std::vector<Case> cases;
    const std::string D = HM_MESH_DATA;
    if (!mesh_arg.empty()) {
        if (modes_arg <= 0) {
            std::cerr << "bench_bake: --mesh needs --modes K (K > 0)\n";
            return 2;
        }
        cases.push_back({fs::path(mesh_arg).stem().string(), mesh_arg, modes_arg, true});
    } else {
        cases = {{"bar1", D + "/bar1.node", 100, false},
                 {"bar2", D + "/bar2.node", 200, true},
                 {"gargoyle", D + "/gargoyle.node", 50, false},
                 {"armadillo", D + "/armadillo.node", 100, true},
                 {"dragon", D + "/dragon.node", 50, false}};
    }
    const bool dumping = !dump_dir.empty();
    if (dumping) fs::create_directories(dump_dir);

    std::vector<Row> rows;
    for (const auto& c : cases) {
        auto mesh = hm::read_tet_mesh(c.mesh);
        if (!mesh) {
            std::cerr << "bench_bake: " << mesh.message() << "\n";
            return 1;
        }
        std::optional<hm::SurfaceMesh> surf;
        const std::string sp = use_surface ? surface_for(c.mesh) : std::string();
        if (!sp.empty()) {
            auto s = hm::read_surface(sp);
            if (!s) {
                std::cerr << "bench_bake: " << s.message() << "\n";
                return 1;
            }
            surf = std::move(s.value());
        }
        const hm::SceneDesc scene = make_scene(c.modes);
        Row row;
        row.name = c.name;
        row.tets = static_cast<int>(mesh->tets.size());
        row.nodes = static_cast<int>(mesh->nodes.size());
        row.dofs = 3 * row.nodes;
        row.modes = c.modes;
        row.hires = surf.has_value();
        for (int rep = 0; rep < repeat; ++rep) {
            const double c0 = process_cpu_s();
            auto model = hm::bake(*mesh, surf ? &*surf : nullptr, scene);
            row.cpu_runs.push_back(process_cpu_s() - c0);
            if (!model) {
                std::cerr << "bench_bake: " << c.name << ": " << model.message() << "\n";
                return 1;
            }
            if (rep == 0) {
                row.render_vertices = static_cast<int>(model->render.rest.size());
                row.eigenvalues = model->regions[0].eigenvalues;
                for (const auto& w : model->info.warnings) std::cerr << "  [" << c.name << "] warning: " << w << "\n";
            }
            for (const auto& [stage, sec] : model->info.stage_seconds) {
                if (!row.stage_runs.count(stage)) row.stage_names.push_back(stage);
                row.stage_runs[stage].push_back(sec);
            }
            row.total_runs.push_back(model->info.total_seconds);
            std::cerr << "  " << c.name << " bake " << rep + 1 << "/" << repeat << ": " << fmt(model->info.total_seconds)
                      << " s\n";
        }
        if (dumping && c.dump) {
            const std::vector<double> E(mesh->tets.size(), 1e6), nu(mesh->tets.size(), 0.45),
                rho(mesh->tets.size(), 1000.0);
            const auto A = hm::fem::assemble(mesh->nodes, mesh->tets, E, nu, rho, false);
            // Free floating: every DOF is free, so K and M are the full matrices.
            const std::string kp = dump_dir + "/" + c.name + "_K.mtx", mp = dump_dir + "/" + c.name + "_M.mtx";
            if (!write_mm_symmetric(A.K, kp) || !write_mm_symmetric(A.M, mp)) {
                std::cerr << "bench_bake: cannot write " << kp << " / " << mp << "\n";
                return 1;
            }
            std::cerr << "  wrote " << kp << ", " << mp << "\n";
        }
        rows.push_back(std::move(row));
    }

    // scipy eigsh on the dumped matrices, in the same run.
    if (dumping && use_scipy) {
        std::string cmd = python + " \"" + script + "\" --dir \"" + dump_dir + "\" --repeat " + std::to_string(repeat) +
                          " --json \"" + dump_dir + "/scipy.json\"";
        bool any = false;
        for (const auto& c : cases)
            if (c.dump) cmd += " " + c.name + ":" + std::to_string(c.modes), any = true;
        if (any) {
            std::cerr << "  running: " << cmd << "\n";
            std::cout.flush();
            const int rc = std::system(cmd.c_str());
            if (rc != 0) {
                std::cerr << "bench_bake: scipy script failed (rc " << rc << ")\n";
            } else {
                std::ifstream in(dump_dir + "/scipy.json");
                json j;
                try {
                    in >> j;
                } catch (const std::exception& e) {
                    std::cerr << "bench_bake: bad scipy.json: " << e.what() << "\n";
                }
                for (auto& row : rows) {
                    if (!j.contains(row.name)) continue;
                    const auto& e = j[row.name];
                    row.scipy_median = e.value("median_s", 0.0);
                    row.scipy_cpu = e.value("cpu_median_s", 0.0);
                    row.scipy_runs = e.value("runs_s", std::vector<double>{});
                    const auto ev = e.value("eigenvalues", std::vector<double>{});
                    // Compare elastic eigenvalues (ours: index >= rigid modes); scipy's lowest 6 are ~0.
                    double worst = 0;
                    int cnt = 0;
                    const double scale = row.eigenvalues.size() ? row.eigenvalues.maxCoeff() : 1.0;
                    for (int i = 6; i < static_cast<int>(std::min<size_t>(ev.size(), row.eigenvalues.size())); ++i) {
                        worst = std::max(worst, std::abs(ev[i] - row.eigenvalues[i]) / std::max(row.eigenvalues[i], 1e-12 * scale));
                        ++cnt;
                    }
                    if (cnt) row.scipy_max_rel_diff = worst;
                }
            }
        }
    }

    // Markdown table: medians over `repeat` bakes.
    std::vector<std::string> stages;
    for (const auto& r : rows)
        for (const auto& s : r.stage_names)
            if (std::find(stages.begin(), stages.end(), s) == stages.end()) stages.push_back(s);
    std::cout << "\nBake times, median of " << repeat << " bakes [s] (free-floating, E 1e6, nu 0.45, rho 1000)\n\n";
    std::cout << "| model | tets | nodes | modes | render verts |";
    for (const auto& s : stages) std::cout << " " << s << " |";
    std::cout << " **total** | CPU s | scipy eigsh (CPU s) | eigensolve / eigsh | total / eigsh |\n|---|---:|---:|---:|---:|";
    for (size_t i = 0; i < stages.size(); ++i) std::cout << "---:|";
    std::cout << "---:|---:|---:|---:|---:|\n";
    for (const auto& r : rows) {
        std::cout << "| " << r.name << " | " << r.tets << " | " << r.nodes << " | " << r.modes << " | "
                  << r.render_vertices << (r.hires ? " (hires)" : " (tet bdry)") << " |";
        for (const auto& s : stages) std::cout << " " << (r.stage_runs.count(s) ? fmt(median(r.stage_runs.at(s))) : "-") << " |";
        const double tot = median(r.total_runs);
        std::cout << " **" << fmt(tot) << "** | " << fmt(median(r.cpu_runs)) << " |";
        if (r.scipy_median) {
            const double eig = r.stage_runs.count("eigensolve") ? median(r.stage_runs.at("eigensolve")) : 0.0;
            std::cout << " " << fmt(*r.scipy_median) << " (" << fmt(r.scipy_cpu) << ") | " << fmt(eig / *r.scipy_median, 2) << " | "
                      << fmt(tot / *r.scipy_median, 2) << " |";
        } else {
            std::cout << " - | - | - |";
        }
        std::cout << "\n";
    }
    for (const auto& r : rows)
        if (r.scipy_max_rel_diff >= 0)
            std::cout << "\n" << r.name << ": max relative difference of the elastic eigenvalues, ours vs eigsh: "
                      << r.scipy_max_rel_diff;
    std::cout << "\n";

    if (!json_out.empty()) {
        json j = json::array();
        for (const auto& r : rows) {
            json e;
            e["model"] = r.name;
            e["tets"] = r.tets;
            e["nodes"] = r.nodes;
            e["modes"] = r.modes;
            e["render_vertices"] = r.render_vertices;
            e["hires_surface"] = r.hires;
            json st;
            for (const auto& s : r.stage_names) st[s] = {{"median_s", median(r.stage_runs.at(s))}, {"runs_s", r.stage_runs.at(s)}};
            e["stages"] = st;
            e["total"] = {{"median_s", median(r.total_runs)}, {"runs_s", r.total_runs}};
            e["process_cpu"] = {{"median_s", median(r.cpu_runs)}, {"runs_s", r.cpu_runs}};
            if (r.scipy_median) {
                e["scipy_eigsh"] = {{"median_s", *r.scipy_median}, {"runs_s", r.scipy_runs}, {"cpu_median_s", r.scipy_cpu}};
                e["eigenvalue_max_rel_diff_vs_scipy"] = r.scipy_max_rel_diff;
            }
            j.push_back(e);
        }
        std::ofstream(json_out) << j.dump(2) << "\n";
    }
    return 0;
}
