// Contact between planned bodies, colliders, engine contacts and each other (docs/CONTACT.md).
// Internal to the runtime: World::step plans every body (the bilateral solve), calls
// solve_contacts, then commits.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "hybridmodal/colliders.hpp"
#include "runtime/body.hpp"

namespace hm::rt {

/// Finds the contacts of this step (swept, speculative) and solves them with projected
/// Gauss-Seidel on the constrained responses of the bodies (velocity changes that keep each
/// body's fortified rows and manipulation constraints): unilateral normal impulses, Coulomb
/// friction (circular cone), restitution on impact. Changes works[i].u1 / q1 of bodies in contact.
/// Sleeping bodies (Body::asleep; not planned) are left out, unless an awake body comes within
/// reach of them: then `wake(i)` is called, which must wake and plan body i (false: it failed,
/// and the body is left out).
/// `correction`: a second pass of the same step, after a first one changed u1 / q1. The rows
/// are relinearised where the first pass put the bodies; its impulses (the bodies' contact_warm)
/// are already in u1, so they start the sweeps without being applied again. Engine contacts
/// were consumed by the first pass.
void solve_contacts(const std::vector<Body*>& bodies, std::vector<StepWork>& works,
                    const std::vector<const Collider*>& colliders, const ContactSettings& settings,
                    const Eigen::Vector3d& gravity, const std::function<bool(int)>& wake, bool correction = false);

/// Checks the settings; `where` starts the message.
Status validate_contact_settings(const ContactSettings& settings, const std::string& where);

}  // namespace hm::rt
