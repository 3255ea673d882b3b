// The viewer's simulation: scene actions (as cmd_simulate.cpp plays them), user
// constraints, reset and background rebakes.
#include "viewer/viewer_sim.hpp"
#include "cli/model_cache.hpp"

#include <algorithm>
#include <cmath>

namespace hm::viewer {
namespace {

constexpr double kSoftDrag = 1e3;  // the default soft-drag stiffness of `simulate`

Eigen::Matrix3d rot(const Eigen::Vector3d& w) {
    const double a = w.norm();
    return a > 0 ? Eigen::AngleAxisd(a, w / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

Eigen::Vector3d log_rot(const Eigen::Matrix3d& R) {
    const Eigen::AngleAxisd aa(R);
    return aa.angle() * aa.axis();
}

}  // namespace

Result<std::unique_ptr<ViewerSim>> ViewerSim::create(const std::string& scene_path, const std::string& model_path,
                                                     std::unique_ptr<ReconstructionBackend> backend) {
    auto sc = load_scene(scene_path);
    if (!sc) return sc.status();
    std::unique_ptr<ViewerSim> s(new ViewerSim());
    s->scene_ = std::move(sc.value());
    Result<Model> m = model_path.empty() ? cli::bake_scene_cached(s->scene_) : load_model(model_path);
    if (!m) return m.status();
    if (m->regions.size() != s->scene_.regions.size())
        return Result<std::unique_ptr<ViewerSim>>::failure(model_path + " does not match " + scene_path + ": " +
                                                           std::to_string(m->regions.size()) + " regions, the scene has " +
                                                           std::to_string(s->scene_.regions.size()));
    for (size_t r = 0; r < m->regions.size(); ++r)
        if (m->regions[r].name != s->scene_.regions[r].name)
            return Result<std::unique_ptr<ViewerSim>>::failure(model_path + " does not match " + scene_path + ": region " +
                                                               std::to_string(r) + " is '" + m->regions[r].name +
                                                               "', the scene's is '" + s->scene_.regions[r].name + "'");
    s->model_ = std::make_shared<const Model>(std::move(m.value()));
    // The mode counts the rebakes start from: the scene's, or the model's for "all" / a loaded model.
    for (size_t r = 0; r < s->scene_.regions.size(); ++r) {
        auto& R = s->scene_.regions[r];
        if (R.kind == RegionKind::Deformable && (R.all_modes || !model_path.empty())) {
            R.modes = std::max(1, s->model_->regions[r].modes() - s->model_->regions[r].rigid_modes);
            R.all_modes = false;
        }
    }
    WorldDesc wd;
    wd.gravity = s->scene_.simulation.gravity;
    wd.threads = s->scene_.instances.size() > 1 ? 2 : 1;  // one body: nothing to run in parallel
    s->world_ = World(wd);
    if (backend) s->world_.set_backend(std::move(backend));
    // The scene's colliders (kinematic, static here). Errors name the collider's JSON path.
    for (const auto& cd : s->scene_.colliders) {
        auto c = make_collider(cd);
        if (!c) return c.status();
        if (auto id = s->world_.add_collider(*c); !id) return Status::error(cd.where + ": " + id.message());
    }
    s->warping_ = s->scene_.simulation.warping;
    // Body 0 is the first instance (scene.initial mirrors it); the others follow it.
    if (auto st = s->create_body(std::nullopt); !st) return st;
    if (auto st = s->create_other_bodies({}); !st) return st;
    if (auto st = s->start_actions(); !st) return st;
    return s;
}

ViewerSim::~ViewerSim() {
    if (bake_thread_.joinable()) bake_thread_.join();
}

namespace {

// A free body placed where a kept frame is, with its velocities.
void place_at_frame(BodyDesc& bd, const FrameState& f, const Model& m) {
    const Eigen::Matrix3d R = f.orientation.toRotationMatrix();
    bd.transform.linear() = R;
    bd.transform.translation() = f.position - R * m.frame_com;
    bd.linear_velocity = f.velocity;
    bd.angular_velocity = f.angular_velocity;
}

}  // namespace

BodyDesc ViewerSim::body_desc(const InitialState& in) const {
    BodyDesc bd = hm::body_desc(scene_.simulation, in, *model_);
    bd.warping = warping_;  // the viewer's toggle
    return bd;
}

Status ViewerSim::create_body(const std::optional<FrameState>& keep) {
    const Model& m = *model_;
    BodyDesc bd = body_desc(scene_.initial);
    if (keep && keep->floating && m.floating) {
        place_at_frame(bd, *keep, m);
    } else if (keep) {
        bd.transform = desc_.transform;  // anchored: the same placement
    }
    auto b = world_.create_body(model_, bd);
    if (!b) return b.status();
    body_ = *b;
    desc_ = bd;
    return Status::ok();
}

Status ViewerSim::create_other_bodies(const std::vector<std::optional<FrameState>>& keep) {
    const Model& m = *model_;
    for (size_t i = 1; i < scene_.instances.size(); ++i) {
        BodyDesc bd = body_desc(scene_.instances[i]);
        const std::optional<FrameState>* k = i - 1 < keep.size() ? &keep[i - 1] : nullptr;
        if (k && *k && (*k)->floating && m.floating) place_at_frame(bd, **k, m);
        auto b = world_.create_body(model_, bd);
        if (!b) return Status::error(scene_.path + ": instances[" + std::to_string(i) + "]: " + b.message());
        others_.push_back(*b);
    }
    return Status::ok();
}

void ViewerSim::destroy_other_bodies() {
    for (const BodyId b : others_)
        if (world_.is_valid(b)) (void)world_.destroy_body(b);  // valid (checked): cannot fail
    others_.clear();
}

Status ViewerSim::start_actions() {
    live_.clear();
    actions_on_ = true;
    const Model& m = *model_;
    for (const auto& act : scene_.actions) {
        LiveAction l;
        l.a = &act;
        if (act.type == ActionDesc::Type::Force) {
            for (size_t i = 0; i < m.rest_positions.size(); ++i)
                if (act.box.contains(m.rest_positions[i])) l.nodes.push_back(static_cast<int>(i));
        } else if (act.type == ActionDesc::Type::Drag) {
            int best = 0;
            for (size_t i = 0; i < m.rest_positions.size(); ++i)
                if ((m.rest_positions[i] - act.near).norm() < (m.rest_positions[best] - act.near).norm())
                    best = static_cast<int>(i);
            l.nodes.push_back(best);
            const double k = act.soft ? (act.stiffness > 0 ? act.stiffness : kSoftDrag) : 0.0;
            auto c = world_.add_position_constraint(body_, best, eval_keys(act.keys, action_time_), k);
            if (!c) return Status::error(scene_.path + ": drag action: " + c.message());
            l.c = *c;
        } else {
            for (size_t r = 0; r < m.regions.size(); ++r)
                if (m.regions[r].name == act.region) l.region = static_cast<int>(r);
            if (l.region < 0) return Status::error(scene_.path + ": orient action: no region '" + act.region + "'");
            auto c = world_.add_region_orientation_constraint(body_, l.region, eval_keys(act.keys, action_time_));
            if (!c) return Status::error(scene_.path + ": orient action: " + c.message());
            l.c = *c;
        }
        live_.push_back(std::move(l));
    }
    return Status::ok();
}

void ViewerSim::stop_actions() {
    for (auto& l : live_)
        if (!l.c.is_null() && world_.is_valid(l.c)) (void)world_.remove_constraint(l.c);  // valid: cannot fail
    live_.clear();
    actions_on_ = false;
}

Status ViewerSim::set_actions(bool on) {
    if (on == actions_on_) return Status::ok();
    if (!on) {
        stop_actions();
        return Status::ok();
    }
    if (dragging() || twisting()) return Status::error("let go of the body first");
    return start_actions();
}

Status ViewerSim::step() {
    const double h = dt();
    if (actions_on_) {
        const double t1 = action_time_ + h;
        for (auto& l : live_) {
            if (l.a->type == ActionDesc::Type::Force) {
                if (action_time_ >= l.a->start && action_time_ < l.a->end)
                    for (int n : l.nodes)
                        if (auto st = world_.add_node_force(body_, n, l.a->force); !st) return st;
            } else if (auto st = world_.set_constraint_target(l.c, eval_keys(l.a->keys, t1)); !st) {
                return st;
            }
        }
    }
    if (dragging() && drag_applied_ != drag_target_) {
        // This step's share of the mouse's motion since the last step (spread_drag).
        drag_applied_ += (drag_target_ - drag_applied_) / drag_steps_left_;
        if (auto st = world_.set_constraint_target(user_c_, drag_applied_); !st) return st;
    }
    drag_steps_left_ = std::max(1, drag_steps_left_ - 1);
    if (auto st = world_.step(h); !st) {
        last_error_ = st.message();
        return st;
    }
    time_ += h;
    if (actions_on_) action_time_ += h;
    return Status::ok();
}

Status ViewerSim::reset() {
    end_manipulation();
    stop_actions();
    if (auto st = world_.destroy_body(body_); !st) return st;
    destroy_other_bodies();
    time_ = action_time_ = 0;
    if (auto st = create_body(std::nullopt); !st) return st;
    if (auto st = create_other_bodies({}); !st) return st;
    return start_actions();
}

void ViewerSim::set_warping(bool on) {
    warping_ = on;
    // The sim's own live bodies: set_warping fails only for a handle that is not one.
    (void)world_.set_warping(body_, on);
    for (const BodyId b : others_) (void)world_.set_warping(b, on);
}

bool ViewerSim::anchored(int node) const {
    const Model& m = *model_;
    if (node < 0 || node >= static_cast<int>(m.node_copies.size())) return false;
    for (const auto& [r, l] : m.node_copies[node])
        if (!m.regions[r].anchored.empty() && m.regions[r].anchored[l]) return true;
    return false;
}

Status ViewerSim::add_drag_constraint() {
    auto c = world_.add_position_constraint(body_, drag_node_, drag_target_, drag_soft_ ? kSoftDrag : 0.0);
    if (!c) return c.status();
    user_c_ = *c;
    drag_applied_ = drag_target_;
    return Status::ok();
}

Status ViewerSim::begin_drag(int node, const Eigen::Vector3d& target, bool soft) {
    end_manipulation();
    if (anchored(node)) return Status::error("node " + std::to_string(node) + " is anchored");
    stop_actions();
    drag_node_ = node;
    drag_soft_ = soft;
    drag_target_ = target;
    if (auto st = add_drag_constraint(); !st) {
        drag_node_ = -1;
        return st;
    }
    ++constraints_created_;
    return Status::ok();
}

Status ViewerSim::move_drag(const Eigen::Vector3d& target) {
    if (!dragging()) return Status::ok();
    if (!target.allFinite()) return Status::error("move_drag: non-finite target");
    drag_target_ = target;  // the constraint follows in step() (spread_drag)
    return Status::ok();
}

Eigen::Matrix3d ViewerSim::model_to_world_rotation() const {
    auto fr = world_.frame(body_);
    if (fr && fr->floating) return fr->orientation.toRotationMatrix();
    return desc_.transform.linear();
}

Eigen::Vector3d ViewerSim::region_rotation(int region) const {
    Eigen::VectorXd q, v;
    if (!world_.get_state(body_, q, v)) return Eigen::Vector3d::Zero();
    const RegionModel& R = model_->regions[region];
    if (R.local_nodes() == 0 || R.modes() == 0) return Eigen::Vector3d::Zero();
    return R.psi.topRows<3>() * q.segment(R.offset, R.modes());
}

Status ViewerSim::add_twist_constraint() {
    auto c = world_.add_region_orientation_constraint(body_, twist_region_, twist_target_);
    if (!c) return c.status();
    user_c_ = *c;
    return Status::ok();
}

Status ViewerSim::begin_twist(int region) {
    end_manipulation();
    if (region < 0 || region >= static_cast<int>(model_->regions.size()) ||
        model_->regions[region].kind != RegionKind::Rigid)
        return Status::error("not a rigid region");
    stop_actions();
    twist_region_ = region;
    twist_start_ = twist_target_ = region_rotation(region);
    if (auto st = add_twist_constraint(); !st) {
        twist_region_ = -1;
        return st;
    }
    ++constraints_created_;
    return Status::ok();
}

Status ViewerSim::set_twist(double angle, const Eigen::Vector3d& axis) {
    if (!twisting()) return Status::ok();
    const Eigen::Vector3d a = model_to_world_rotation().transpose() * axis;
    Eigen::Vector3d w = log_rot(Eigen::AngleAxisd(angle, a.normalized()).toRotationMatrix() * rot(twist_start_));
    // The rotation vector of the same rotation nearest the last target (no jump at pi).
    const double n = w.norm();
    if (n > 1e-9) {
        const Eigen::Vector3d alt = w * (1.0 - 2.0 * M_PI / n);
        if ((alt - twist_target_).norm() < (w - twist_target_).norm()) w = alt;
    }
    twist_target_ = w;
    return world_.set_constraint_target(user_c_, w);
}

void ViewerSim::end_manipulation() {
    if (!user_c_.is_null() && world_.is_valid(user_c_)) (void)world_.remove_constraint(user_c_);  // valid: cannot fail
    user_c_ = {};
    drag_node_ = -1;
    twist_region_ = -1;
}

int ViewerSim::deformable_modes() const {
    int k = 0;
    for (const auto& R : model_->regions)
        if (R.kind == RegionKind::Deformable) k += R.modes();
    return k;
}

bool ViewerSim::request_modes(int direction, std::string& why) {
    if (bake_thread_.joinable()) {
        why = "a rebake is already running";
        return false;
    }
    SceneDesc next = scene_;
    bool changed = false;
    for (size_t r = 0; r < next.regions.size(); ++r) {
        auto& R = next.regions[r];
        if (R.kind != RegionKind::Deformable) continue;
        const RegionModel& M = model_->regions[r];
        int free = 0;
        for (size_t i = 0; i < M.anchored.size(); ++i) free += M.anchored[i] ? 0 : 3;
        const int k = R.modes;
        const int want = direction > 0 ? k + std::max(1, k / 4) : k - std::max(1, k / 5);
        const int limit = std::max(1, std::min(free - 6, 400));  // dense-ish solves above that take long
        R.modes = std::clamp(want, 1, std::max(1, limit));
        R.all_modes = false;
        changed = changed || R.modes != k;
    }
    if (!changed) {
        why = direction > 0 ? "no more modes" : "at the fewest modes";
        return false;
    }
    bake_done_ = false;
    bake_result_.reset();
    pending_scene_ = next;
    bake_thread_ = std::thread([this, next] {
        bake_result_.emplace(cli::bake_scene_cached(next));
        bake_done_ = true;
    });
    return true;
}

Result<bool> ViewerSim::poll_rebake(const std::function<void(const ModelPtr&)>& before_swap) {
    if (!bake_thread_.joinable() || !bake_done_.load()) return false;
    bake_thread_.join();
    Result<Model> r = std::move(*bake_result_);
    bake_result_.reset();
    if (!r) {
        last_error_ = "rebake: " + r.message();
        return Result<bool>::failure(last_error_);
    }
    // Keep the floating frame; the modal state of the new basis starts at rest.
    std::optional<FrameState> keep;
    if (auto fr = world_.frame(body_)) keep = *fr;
    std::vector<std::optional<FrameState>> keep_others;
    for (const BodyId b : others_) {
        auto fr = world_.frame(b);
        keep_others.push_back(fr ? std::optional<FrameState>(*fr) : std::nullopt);
    }
    const int node = drag_node_, region = twist_region_;
    const bool soft = drag_soft_;
    const Eigen::Vector3d target = drag_target_, tstart = twist_start_, ttarget = twist_target_;
    const bool actions = actions_on_;
    end_manipulation();
    stop_actions();
    if (before_swap) before_swap(model_);
    if (auto st = world_.destroy_body(body_); !st) return st;
    destroy_other_bodies();
    model_ = std::make_shared<const Model>(std::move(r.value()));
    scene_ = pending_scene_;
    if (auto st = create_body(keep); !st) return st;
    if (auto st = create_other_bodies(keep_others); !st) return st;
    if (actions)
        if (auto st = start_actions(); !st) return st;
    if (node >= 0) {
        drag_node_ = node;
        drag_soft_ = soft;
        drag_target_ = target;
        if (auto st = add_drag_constraint(); !st) drag_node_ = -1;
    } else if (region >= 0) {
        twist_region_ = region;
        twist_start_ = tstart;
        twist_target_ = ttarget;
        if (auto st = add_twist_constraint(); !st) twist_region_ = -1;
    }
    ++rebakes_;
    return true;
}

}  // namespace hm::viewer
