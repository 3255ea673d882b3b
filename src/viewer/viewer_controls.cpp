// The viewer's controls: every input event (GLFW or script) goes through
// ViewerApp::handle_event.
#include <cmath>

#include "viewer/picking.hpp"
#include "viewer/viewer_state.hpp"

namespace hm::viewer {

void ViewerApp::flash(const std::string& message) {
    flash_text = message;
    flash_until = std::chrono::steady_clock::now() + std::chrono::seconds(3);
}

void ViewerApp::handle_event(const InputEvent& e) {
    const VkExtent2D ext = swapchain->extent();
    const double w = ext.width, h = ext.height;
    switch (e.type) {
        case InputEvent::Type::CursorPos: {
            const double dx = e.x - cursor_x, dy = e.y - cursor_y;
            cursor_x = e.x;
            cursor_y = e.y;
            switch (mouse) {
                case Mouse::Orbit: camera.orbit(dx, dy); break;
                case Mouse::Pan: camera.pan(dx, dy, h); break;
                case Mouse::Drag:
                    if (auto p = ray_plane(camera.pixel_ray(e.x, e.y, w, h), drag_plane_point, drag_plane_normal))
                        if (auto st = sim->move_drag(*p); !st) flash("drag: " + st.message());
                    break;
                case Mouse::Twist:
                    // pi per window width, about the view axis (dragging right turns it clockwise on screen).
                    if (auto st = sim->set_twist(M_PI * (e.x - press_x) / std::max(1.0, w), camera.forward()); !st)
                        flash("twist: " + st.message());
                    break;
                case Mouse::None: break;
            }
            break;
        }
        case InputEvent::Type::MouseButton:
            if (e.press) {
                if (mouse == Mouse::None) begin_mouse(e.button, e.mods, cursor_x, cursor_y);
            } else {
                end_mouse();
            }
            break;
        case InputEvent::Type::Scroll: camera.zoom(e.y); break;
        case InputEvent::Type::Key:
            if (e.press) on_key(e.key, e.mods);
            break;
    }
}

void ViewerApp::begin_mouse(int button, int mods, double x, double y) {
    const VkExtent2D ext = swapchain->extent();
    const double w = ext.width, h = ext.height;
    press_x = x;
    press_y = y;
    const bool shift = (mods & GLFW_MOD_SHIFT) != 0;
    if (button == GLFW_MOUSE_BUTTON_MIDDLE || (button == GLFW_MOUSE_BUTTON_LEFT && shift)) {
        mouse = shift ? Mouse::Pan : Mouse::Orbit;
        return;
    }
    if (button != GLFW_MOUSE_BUTTON_LEFT && button != GLFW_MOUSE_BUTTON_RIGHT) return;
    // Pick: the current tet-mesh boundary (node positions read back only now).
    std::vector<Eigen::Vector3d> x_nodes;
    if (auto st = sim->world().node_positions(sim->body(), x_nodes); !st) {
        flash("pick: " + st.message());
        return;
    }
    const Ray ray = camera.pixel_ray(x, y, w, h);
    const auto hit = pick(*sim->model(), x_nodes, ray);
    if (button == GLFW_MOUSE_BUTTON_LEFT) {
        if (!hit) {
            mouse = Mouse::Orbit;
            return;
        }
        const Eigen::Vector3d p = x_nodes[hit->node];
        if (auto st = sim->begin_drag(hit->node, p, soft_drag); !st) {
            flash("cannot drag: " + st.message());
            mouse = Mouse::Orbit;
            return;
        }
        mouse = Mouse::Drag;
        drag_plane_point = p;
        drag_plane_normal = camera.forward();
        drag_start = p;
        dragged_node = hit->node;
        ++drags;
        return;
    }
    // Right button: twist a rigid part.
    if (!hit) return;
    const int region = rigid_region_of_node(*sim->model(), hit->node);
    if (region < 0) {
        flash("right-drag a rigid part to twist it");
        return;
    }
    if (auto st = sim->begin_twist(region); !st) {
        flash("cannot twist: " + st.message());
        return;
    }
    mouse = Mouse::Twist;
    twist_start = sim->region_rotation(region);
    ++twists;
    flash("twisting '" + sim->model()->regions[region].name + "'");
}

void ViewerApp::end_mouse() {
    if (mouse == Mouse::Drag && sim->dragging()) {
        std::vector<Eigen::Vector3d> x_nodes;
        if (auto st = sim->world().node_positions(sim->body(), x_nodes); !st) {
            flash("drag: " + st.message());
        } else {
            drag_displacement = (x_nodes[sim->drag_node()] - drag_start).norm();
            max_drag_displacement = std::max(max_drag_displacement, drag_displacement);
        }
    }
    if (mouse == Mouse::Twist && sim->twisting()) {
        // The angle the handle turned: |log(R_now R_start^T)|.
        auto R = [](const Eigen::Vector3d& w) {
            const double a = w.norm();
            return a > 0 ? Eigen::AngleAxisd(a, w / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
        };
        const Eigen::Vector3d w = sim->region_rotation(sim->twist_region());
        twist_angle = Eigen::AngleAxisd(R(w) * R(twist_start).transpose()).angle();
        max_twist_angle = std::max(max_twist_angle, twist_angle);
    }
    const bool drag = mouse == Mouse::Drag && sim->dragging();
    if (mouse == Mouse::Drag || mouse == Mouse::Twist) sim->end_manipulation();
    if (drag)  // what a free body was let go with (docs/VIEWER.md, "Throwing")
        if (auto fr = sim->world().frame(sim->body()); fr && fr->floating) {
            release_velocity = fr->velocity;
            max_release_speed = std::max(max_release_speed, fr->velocity.norm());
        }
    mouse = Mouse::None;
}

void ViewerApp::on_key(int key, int mods) {
    switch (key) {
        case GLFW_KEY_ESCAPE:
        case GLFW_KEY_Q: quit = true; break;
        case GLFW_KEY_SPACE:
            paused = !paused;
            accumulator = 0;
            break;
        case GLFW_KEY_N:
            paused = true;
            single_step = true;
            break;
        case GLFW_KEY_R:
            end_mouse();
            if (auto st = sim->reset(); !st) flash("reset failed: " + st.message());
            step_error.clear();
            accumulator = 0;
            flash("reset");
            break;
        case GLFW_KEY_W:
            sim->set_warping(!sim->warping());
            flash(std::string("warping ") + (sim->warping() ? "on" : "off"));
            break;
        case GLFW_KEY_S:
            soft_drag = !soft_drag;
            flash(std::string("drags are now ") + (soft_drag ? "soft (spring)" : "hard"));
            break;
        case GLFW_KEY_A:
            if (auto st = sim->set_actions(!sim->actions_playing()); !st) flash("actions: " + st.message());
            else flash(std::string("scene actions ") + (sim->actions_playing() ? "playing" : "stopped"));
            break;
        case GLFW_KEY_C: {
            std::vector<Eigen::Vector3d> x;
            if (auto st = sim->world().node_positions(sim->body(), x); !st) {
                flash("frame: " + st.message());
                break;
            }
            Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
            for (const auto& p : x) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
            camera.frame_box(lo, hi);
            break;
        }
        case GLFW_KEY_H: show_help = !show_help; break;
        case GLFW_KEY_F:
            follow = !follow;
            flash(std::string("camera follow ") + (follow ? "on (free bodies)" : "off"));
            break;
        case GLFW_KEY_KP_ADD:
        case GLFW_KEY_EQUAL:
        case GLFW_KEY_KP_SUBTRACT:
        case GLFW_KEY_MINUS: {
            const int dir = (key == GLFW_KEY_KP_ADD || key == GLFW_KEY_EQUAL) ? +1 : -1;
            std::string why;
            if (sim->request_modes(dir, why)) {
                bake_note = "baking " + std::to_string(sim->pending_modes()) + " modes...";
            } else {
                flash(why);
            }
            break;
        }
        default: break;
    }
    (void)mods;
}

}  // namespace hm::viewer
