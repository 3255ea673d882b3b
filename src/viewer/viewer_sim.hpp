// hybridmodal viewer — the simulation side: the scene's bodies (one per instance; the
// first is the one the actions and the user drive, the others move under gravity and
// contact) and the scene's colliders in an hm::World,
// the scene's actions (as `simulate` plays them), the user's drag / twist
// constraints, reset, and live mode-count changes (a rebake in a background
// thread, then the body is swapped keeping its floating frame).
#pragma once
#include <algorithm>
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "hybridmodal/hybridmodal.hpp"

namespace hm::viewer {

class ViewerSim {
public:
    /// Loads the scene, bakes it (or loads `model_path`), creates the world with
    /// `backend` (null: CPU) and the body. Errors name the file.
    static Result<std::unique_ptr<ViewerSim>> create(const std::string& scene_path, const std::string& model_path,
                                                     std::unique_ptr<ReconstructionBackend> backend);
    ~ViewerSim();
    ViewerSim(const ViewerSim&) = delete;
    ViewerSim& operator=(const ViewerSim&) = delete;

    /// One step of the scene's dt (actions applied first when they play).
    Status step();
    [[nodiscard]] double dt() const { return scene_.simulation.dt; }
    [[nodiscard]] double time() const { return time_; }
    /// Back to the initial state with the current model; the scene's actions play again.
    Status reset();

    void set_warping(bool on);
    [[nodiscard]] bool warping() const { return warping_; }
    /// The scene's actions: playing, or stopped (by a user drag, or the A key).
    Status set_actions(bool on);
    [[nodiscard]] bool actions_playing() const { return actions_on_; }
    [[nodiscard]] bool has_actions() const { return !scene_.actions.empty(); }

    // ---- user manipulation (one at a time) --------------------------------------------
    /// Position constraint on `node`, its target at `target` (world). Stops the scene's actions.
    /// The constraint wakes a sleeping body (World::add_position_constraint).
    Status begin_drag(int node, const Eigen::Vector3d& target, bool soft);
    /// The drag's new target. The constraint's target gets there over the steps that
    /// spread_drag() announced (one drawn frame's), linearly, so that a hard drag moves the
    /// node at the mouse's speed in every step (not a jump in the first step of a frame and
    /// standing still in the others, which would leave it at rest on release).
    Status move_drag(const Eigen::Vector3d& target);
    /// The next `steps` steps (a frame's) move the drag constraint's target to drag_target()
    /// linearly; afterwards (and by default) each step goes all the way.
    void spread_drag(int steps) { drag_steps_left_ = std::max(1, steps); }
    /// Orientation constraint on rigid region `region`, starting at its current rotation.
    Status begin_twist(int region);
    /// Rotation by `angle` about the world axis `axis` (unit) on top of the start rotation.
    Status set_twist(double angle, const Eigen::Vector3d& axis);
    /// Lets go: the constraint is removed and nothing else changes, so a free body keeps the
    /// velocity the drag gave it (a quick drag and release throws it; docs/VIEWER.md, "Throwing").
    void end_manipulation();
    [[nodiscard]] bool dragging() const { return drag_node_ >= 0; }
    [[nodiscard]] bool twisting() const { return twist_region_ >= 0; }
    [[nodiscard]] int drag_node() const { return drag_node_; }
    [[nodiscard]] const Eigen::Vector3d& drag_target() const { return drag_target_; }
    /// Modal rotation of a region (its first node; model space, rotation vector [rad]).
    [[nodiscard]] Eigen::Vector3d region_rotation(int region) const;
    [[nodiscard]] int twist_region() const { return twist_region_; }
    /// Is any copy of input node `node` anchored?
    [[nodiscard]] bool anchored(int node) const;

    // ---- modes ----------------------------------------------------------------------------
    /// Starts a rebake with more (+1) or fewer (-1) modes per deformable region in a
    /// background thread. False (and why in `why`) if one is running or at the limit.
    bool request_modes(int direction, std::string& why);
    /// A rebake is running or finished but not swapped in yet (poll_rebake).
    [[nodiscard]] bool baking() const { return bake_thread_.joinable(); }
    /// When a rebake finished: calls `before_swap(old model)` (release GPU data of it),
    /// swaps the body (floating frame kept, modal state at rest), re-creates the
    /// manipulation constraint. Returns true if swapped; an error if the bake failed
    /// (the old body stays).
    Result<bool> poll_rebake(const std::function<void(const ModelPtr&)>& before_swap);
    [[nodiscard]] int rebakes() const { return rebakes_; }
    /// Deformable modes the running (or last) rebake asked for.
    [[nodiscard]] int pending_modes() const {
        int k = 0;
        for (const auto& R : pending_scene_.regions)
            if (R.kind == RegionKind::Deformable) k += R.modes;
        return k;
    }

    // ---- access ---------------------------------------------------------------------------
    World& world() { return world_; }
    [[nodiscard]] BodyId body() const { return body_; }
    /// The other instances' bodies (instances[1..], in order); empty for a one-body scene.
    [[nodiscard]] const std::vector<BodyId>& other_bodies() const { return others_; }
    [[nodiscard]] const ModelPtr& model() const { return model_; }
    [[nodiscard]] const SceneDesc& scene() const { return scene_; }
    /// Modes of the deformable regions (sum), and all reduced coordinates.
    [[nodiscard]] int deformable_modes() const;
    [[nodiscard]] int total_modes() const { return model_->total_modes; }
    [[nodiscard]] int constraints_created() const { return constraints_created_; }
    [[nodiscard]] const std::string& last_error() const { return last_error_; }

private:
    ViewerSim() = default;
    /// hm::body_desc (the scene's simulation settings, `in` placed) with the viewer's warping.
    BodyDesc body_desc(const InitialState& in) const;
    Status create_body(const std::optional<FrameState>& keep);
    /// Bodies of instances[1..]; `keep` (one per body, may be empty): their floating frames.
    Status create_other_bodies(const std::vector<std::optional<FrameState>>& keep);
    void destroy_other_bodies();
    Status start_actions();
    void stop_actions();
    Status add_drag_constraint();
    Status add_twist_constraint();
    [[nodiscard]] Eigen::Matrix3d model_to_world_rotation() const;

    SceneDesc scene_;
    World world_;
    ModelPtr model_;
    BodyId body_;
    BodyDesc desc_;
    std::vector<BodyId> others_;
    bool warping_ = true;
    double time_ = 0, action_time_ = 0;

    struct LiveAction {
        const ActionDesc* a = nullptr;
        std::vector<int> nodes;
        ConstraintId c;
        int region = -1;
    };
    std::vector<LiveAction> live_;
    bool actions_on_ = false;

    int drag_node_ = -1;
    bool drag_soft_ = false;
    Eigen::Vector3d drag_target_ = Eigen::Vector3d::Zero();   ///< where the mouse is
    Eigen::Vector3d drag_applied_ = Eigen::Vector3d::Zero();  ///< the constraint's target now
    int drag_steps_left_ = 1;  ///< steps over which drag_applied_ reaches drag_target_
    int twist_region_ = -1;
    Eigen::Vector3d twist_start_ = Eigen::Vector3d::Zero(), twist_target_ = Eigen::Vector3d::Zero();
    ConstraintId user_c_;
    int constraints_created_ = 0;

    std::thread bake_thread_;
    std::atomic<bool> bake_done_{false};
    std::optional<Result<Model>> bake_result_;
    SceneDesc pending_scene_;  ///< the scene the running bake uses (written by the bake thread)
    int rebakes_ = 0;
    std::string last_error_;
};

}  // namespace hm::viewer
