// The .hmodel file: "HMODEL01", u32 version, u64 payload size, u64 FNV-1a(payload), payload.
// The payload is a flat little-endian stream; every read is bounds-checked and
// every count is checked against the bytes left, so a corrupt, truncated or
// foreign file gives an error, never a crash or a huge allocation.
#include <bit>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>

#include "hybridmodal/model.hpp"

namespace hm {
namespace {

static_assert(std::endian::native == std::endian::little, "model files are little endian");
constexpr char kMagic[8] = {'H', 'M', 'O', 'D', 'E', 'L', '0', '1'};

uint64_t fnv1a(const uint8_t* d, size_t n) {
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < n; ++i) {
        h ^= d[i];
        h *= 1099511628211ull;
    }
    return h;
}

struct Writer {
    std::vector<uint8_t> b;
    template <class T>
    void pod(const T& v) {
        const auto* p = reinterpret_cast<const uint8_t*>(&v);
        b.insert(b.end(), p, p + sizeof(T));
    }
    void u64(uint64_t v) { pod(v); }
    void str(const std::string& s) {
        u64(s.size());
        b.insert(b.end(), s.begin(), s.end());
    }
    template <class T>
    void vec(const std::vector<T>& v) {
        u64(v.size());
        const auto* p = reinterpret_cast<const uint8_t*>(v.data());
        b.insert(b.end(), p, p + v.size() * sizeof(T));
    }
    void mat(const Eigen::MatrixXd& m) {
        u64(static_cast<uint64_t>(m.rows()));
        u64(static_cast<uint64_t>(m.cols()));
        const auto* p = reinterpret_cast<const uint8_t*>(m.data());
        b.insert(b.end(), p, p + m.size() * sizeof(double));
    }
    void vecd(const Eigen::VectorXd& v) { mat(v); }
};

struct ReadError {
    std::string what;
};

struct Reader {
    const uint8_t* d;
    size_t n, pos = 0;
    void need(size_t k) const {
        if (k > n - pos) throw ReadError{"truncated payload at byte " + std::to_string(pos)};
    }
    template <class T>
    T pod() {
        need(sizeof(T));
        T v;
        std::memcpy(static_cast<void*>(&v), d + pos, sizeof(T));
        pos += sizeof(T);
        return v;
    }
    uint64_t count(size_t elem) {
        const auto c = pod<uint64_t>();
        if (elem == 0 ? c > (1u << 20) : c > (n - pos) / elem)
            throw ReadError{"bad count " + std::to_string(c) + " at byte " + std::to_string(pos - 8)};
        return c;
    }
    std::string str() {
        const auto c = count(1);
        std::string s(reinterpret_cast<const char*>(d + pos), c);
        pos += c;
        return s;
    }
    template <class T>
    std::vector<T> vec() {
        const auto c = count(sizeof(T));
        std::vector<T> v(c);
        if (c) std::memcpy(static_cast<void*>(v.data()), d + pos, c * sizeof(T));
        pos += c * sizeof(T);
        return v;
    }
    Eigen::MatrixXd mat() {
        const auto r = pod<uint64_t>();
        const auto c = pod<uint64_t>();
        if (r > (1ull << 31) || c > (1ull << 31) || (r && c > (n - pos) / 8 / r))
            throw ReadError{"bad matrix size at byte " + std::to_string(pos - 16)};
        Eigen::MatrixXd m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c));
        if (r * c != 0) std::memcpy(m.data(), d + pos, r * c * 8);
        pos += r * c * 8;
        return m;
    }
    Eigen::VectorXd vecd() {
        Eigen::MatrixXd m = mat();
        if (m.cols() != 1 && m.size() != 0) throw ReadError{"expected a vector at byte " + std::to_string(pos)};
        return Eigen::Map<Eigen::VectorXd>(m.data(), m.size());
    }
};

void write_payload(Writer& w, const Model& m) {
    w.vec(m.rest_positions);
    w.vec(m.tets);
    w.vec(m.tet_region);
    w.u64(m.regions.size());
    for (const auto& r : m.regions) {
        w.str(r.name);
        w.pod(static_cast<uint8_t>(r.kind));
        w.str(r.material_name);
        w.pod(r.material);
        w.vec(r.nodes);
        w.vec(r.tets);
        w.vec(r.anchored);
        w.mat(r.phi);
        w.mat(r.psi);
        w.vecd(r.eigenvalues);
        w.vecd(r.node_mass);
        w.pod(static_cast<int32_t>(r.rigid_modes));
        w.pod(r.mass);
        w.pod(r.center_of_mass);
        w.pod(r.inertia);
    }
    w.u64(m.interfaces.size());
    for (const auto& f : m.interfaces) {
        w.pod(static_cast<int32_t>(f.region_a));
        w.pod(static_cast<int32_t>(f.region_b));
        w.vec(f.nodes);
        w.vec(f.local_a);
        w.vec(f.local_b);
        w.vec(f.constrained);
    }
    w.vec(m.render.rest);
    w.vec(m.render.triangles);
    w.vec(m.render.embedding);
    w.vec(m.render.node_of_vertex);
    w.pod(static_cast<uint8_t>(m.render.from_tet_boundary));
    w.pod(static_cast<uint8_t>(m.info.lumped_mass));
    w.pod(static_cast<int32_t>(m.info.max_constrained_nodes));
    w.str(m.info.mesh_source);
    w.str(m.info.surface_source);
    w.u64(m.info.stage_seconds.size());
    for (const auto& [k, v] : m.info.stage_seconds) {
        w.str(k);
        w.pod(v);
    }
    w.pod(m.info.total_seconds);
    w.u64(m.info.warnings.size());
    for (const auto& s : m.info.warnings) w.str(s);
}

Model read_payload(Reader& r) {
    Model m;
    m.rest_positions = r.vec<Eigen::Vector3d>();
    m.tets = r.vec<std::array<int32_t, 4>>();
    m.tet_region = r.vec<int32_t>();
    const auto nreg = r.count(64);
    m.regions.resize(nreg);
    for (auto& g : m.regions) {
        g.name = r.str();
        const auto kind = r.pod<uint8_t>();
        if (kind > 1) throw ReadError{"bad region kind"};
        g.kind = static_cast<RegionKind>(kind);
        g.material_name = r.str();
        g.material = r.pod<Material>();
        g.nodes = r.vec<int32_t>();
        g.tets = r.vec<int32_t>();
        g.anchored = r.vec<uint8_t>();
        g.phi = r.mat();
        g.psi = r.mat();
        g.eigenvalues = r.vecd();
        g.node_mass = r.vecd();
        g.rigid_modes = r.pod<int32_t>();
        g.mass = r.pod<double>();
        g.center_of_mass = r.pod<Eigen::Vector3d>();
        g.inertia = r.pod<Eigen::Matrix3d>();
    }
    const auto nif = r.count(40);
    m.interfaces.resize(nif);
    for (auto& f : m.interfaces) {
        f.region_a = r.pod<int32_t>();
        f.region_b = r.pod<int32_t>();
        f.nodes = r.vec<int32_t>();
        f.local_a = r.vec<int32_t>();
        f.local_b = r.vec<int32_t>();
        f.constrained = r.vec<int32_t>();
    }
    m.render.rest = r.vec<Eigen::Vector3d>();
    m.render.triangles = r.vec<std::array<int32_t, 3>>();
    m.render.embedding = r.vec<EmbeddedVertex>();
    m.render.node_of_vertex = r.vec<int32_t>();
    m.render.from_tet_boundary = r.pod<uint8_t>() != 0;
    m.info.lumped_mass = r.pod<uint8_t>() != 0;
    m.info.max_constrained_nodes = r.pod<int32_t>();
    m.info.mesh_source = r.str();
    m.info.surface_source = r.str();
    const auto ns = r.count(16);
    for (uint64_t i = 0; i < ns; ++i) {
        auto k = r.str();
        m.info.stage_seconds.emplace_back(std::move(k), r.pod<double>());
    }
    m.info.total_seconds = r.pod<double>();
    const auto nw = r.count(8);
    for (uint64_t i = 0; i < nw; ++i) m.info.warnings.push_back(r.str());
    if (r.pos != r.n) throw ReadError{"trailing bytes after the payload"};
    return m;
}

}  // namespace

std::vector<uint8_t> serialize_model(const Model& model) {
    Writer p;
    write_payload(p, model);
    Writer out;
    out.b.insert(out.b.end(), kMagic, kMagic + 8);
    out.pod(kModelFormatVersion);
    out.u64(p.b.size());
    out.u64(fnv1a(p.b.data(), p.b.size()));
    out.b.insert(out.b.end(), p.b.begin(), p.b.end());
    return out.b;
}

Result<Model> deserialize_model(const uint8_t* data, size_t size, const std::string& source) {
    constexpr size_t header = 8 + 4 + 8 + 8;
    if (size < header || std::memcmp(data, kMagic, 8) != 0)
        return Result<Model>::failure(source + ": not a hybridmodal model file (bad magic)");
    uint32_t version;
    uint64_t psize, sum;
    std::memcpy(&version, data + 8, 4);
    std::memcpy(&psize, data + 12, 8);
    std::memcpy(&sum, data + 20, 8);
    if (version != kModelFormatVersion)
        return Result<Model>::failure(source + ": model format version " + std::to_string(version) +
                                      " is not supported (this build reads version " +
                                      std::to_string(kModelFormatVersion) + "); re-bake the model");
    if (psize != size - header)
        return Result<Model>::failure(source + ": truncated or padded model file (payload " + std::to_string(size - header) +
                                      " bytes, header says " + std::to_string(psize) + ")");
    if (fnv1a(data + header, psize) != sum) return Result<Model>::failure(source + ": checksum mismatch (corrupt model file)");
    try {
        Reader r{data + header, static_cast<size_t>(psize)};
        Model m = read_payload(r);
        if (auto s = m.finalize(); !s) return Result<Model>::failure(source + ": " + s.message());
        return m;
    } catch (const ReadError& e) {
        return Result<Model>::failure(source + ": corrupt model file: " + e.what);
    } catch (const std::exception& e) {
        return Result<Model>::failure(source + ": corrupt model file: " + e.what());
    }
}

Status save_model(const Model& model, const std::string& path) {
    const auto bytes = serialize_model(model);
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    if (!f) return Status::error(path + ": cannot open for writing");
    f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!f) return Status::error(path + ": write failed");
    return Status::ok();
}

Result<Model> load_model(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    if (!f) return Result<Model>::failure(path + ": cannot open model file");
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    return deserialize_model(bytes.data(), bytes.size(), path);
}

}  // namespace hm
