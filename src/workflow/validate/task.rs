//! The `[task]` checks: ranges, the keys a custom task requires or forbids
//! together, and the names it gives, against the scene.

use super::{Checker, MAX_HORIZON, SceneInspector};
use crate::workflow::custom_keys::{CUSTOM_KEYS, position};
use crate::workflow::{TaskKind, Workflow, WorkflowError};

impl Checker<'_> {
    pub(super) fn task(&self, w: &Workflow) -> Result<(), WorkflowError> {
        let t = &w.task;
        self.within("task.horizon", t.horizon, 1, MAX_HORIZON)?;
        let configurations = match t.kind {
            TaskKind::Shipped(kind) => kind.configurations(),
            TaskKind::Custom => 1,
        };
        if configurations == 1 && t.configuration != 0 {
            return Err(self.invalid(
                "task.configuration",
                "0: the task has one configuration (the seed draws its object position)".into(),
                t.configuration.to_string(),
                "remove task.configuration (only panda-shelf has several)".into(),
            ));
        }
        self.within("task.configuration", t.configuration, 0, configurations - 1)?;
        if t.kind != TaskKind::Custom {
            if let Some(k) = CUSTOM_KEYS.iter().find(|k| (k.given)(t)) {
                return Err(WorkflowError::NotAllowed {
                    at: self.origins.at(&format!("task.{}", k.name)),
                    reason: format!("for kind {:?}", t.kind.as_str()),
                    fix: "the shipped tasks fix their sites, threshold and ranges; remove the key, or use kind = \"custom\"".into(),
                });
            }
            return Ok(());
        }
        let custom = "kind = \"custom\"".to_string();
        if let Some(k) = CUSTOM_KEYS.iter().find(|k| k.required && !(k.given)(t)) {
            let key = format!("task.{}", k.name);
            return Err(self.missing(&key, custom, &(k.expected)(), k.example));
        }
        if t.object_site.is_none() && t.object_body.is_none() {
            return Err(self.missing(
                "task.object_site",
                custom,
                "a site name (or task.object_body, a body name)",
                "object_site = \"handle\"",
            ));
        }
        // Keys that name one thing two ways: (key, the other key, both given, fix).
        for (key, with, both, fix) in [
            (
                "object_body",
                "object_site",
                t.object_site.is_some() && t.object_body.is_some(),
                "the object is measured at a site or at a body, not both: remove one",
            ),
            (
                "finger_joints",
                "finger_actuators",
                t.finger_actuators.is_some() && t.finger_joints.is_some(),
                "name the finger actuators or the joints they drive, not both: remove one",
            ),
        ] {
            if both {
                return Err(WorkflowError::NotAllowed {
                    at: self.origins.at(&format!("task.{key}")),
                    reason: format!("together with task.{with}"),
                    fix: fix.into(),
                });
            }
        }
        if t.object_offset.is_some() && t.object_body.is_none() {
            return Err(self.missing(
                "task.object_body",
                "task.object_offset".into(),
                "a body name",
                "object_body = \"drawer_link\"",
            ));
        }
        if let Some(joints) = &t.arm_joints
            && joints.len() != 7
        {
            return Err(self.invalid(
                "task.arm_joints",
                "exactly 7 joint names (crto's state holds 7 arm joints)".into(),
                format!("{} names", joints.len()),
                "name the arm's seven joints from base to wrist".into(),
            ));
        }
        if let Some(steps) = t.settle_steps {
            self.within("task.settle_steps", steps, 0, 10_000)?;
        }
        if t.object_joint_init.is_some() && t.object_joint.is_none() {
            return Err(self.missing(
                "task.object_joint",
                "task.object_joint_init".into(),
                "a joint name",
                "object_joint = \"goal_slidey\"",
            ));
        }
        if t.tcp_sites.as_ref().is_some_and(Vec::is_empty) {
            return Err(self.invalid(
                "task.tcp_sites",
                "at least one site name".into(),
                "an empty array".into(),
                "name the hand's site(s), e.g. tcp_sites = [\"rightEndEffector\", \"leftEndEffector\"]".into(),
            ));
        }
        if let Some(threshold) = t.success_threshold {
            self.positive("task.success_threshold", threshold)?;
        }
        // TOML spells nan and inf; MuJoCo would simulate garbage that scores.
        for (key, value) in [
            ("hand_init", t.hand_init),
            ("object_low", t.object_low),
            ("object_high", t.object_high),
            ("object_offset", t.object_offset),
        ] {
            if let Some(v) = value
                && v.iter().any(|c| !c.is_finite())
            {
                return Err(self.invalid(
                    &format!("task.{key}"),
                    position(),
                    format!("{v:?}"),
                    format!("give task.{key} three finite numbers, e.g. [0.0, 0.6, 0.2]"),
                ));
            }
        }
        if let Some(v) = t.object_joint_init
            && !v.is_finite()
        {
            return Err(self.invalid(
                "task.object_joint_init",
                "a finite joint position".into(),
                v.to_string(),
                "give task.object_joint_init a finite number, e.g. 0.0".into(),
            ));
        }
        if let (Some(low), Some(high)) = (t.object_low, t.object_high)
            && low.iter().zip(&high).any(|(l, h)| l > h)
        {
            return Err(self.invalid(
                "task.object_high",
                format!("every coordinate >= task.object_low's {low:?}"),
                format!("{high:?}"),
                "swap or fix the bounds of the object's range".into(),
            ));
        }
        Ok(())
    }

    pub(super) fn scene(
        &self,
        w: &Workflow,
        inspector: &dyn SceneInspector,
    ) -> Result<(), WorkflowError> {
        let scene = &w.task.scene;
        let read = |result: Result<Vec<String>, String>| {
            result.map_err(|message| WorkflowError::Scene {
                at: self.origins.at("task.scene"),
                scene: scene.clone(),
                message,
            })
        };
        let sites = read(inspector.sites(scene))?;
        if w.task.kind != TaskKind::Custom {
            let missing: Vec<String> = w
                .task
                .kind
                .required_sites()
                .into_iter()
                .filter(|s| !sites.contains(s))
                .collect();
            if !missing.is_empty() {
                return Err(WorkflowError::MissingSites {
                    at: self.origins.at("task.scene"),
                    kind: w.task.kind.as_str().to_string(),
                    scene: scene.clone(),
                    missing,
                    available: sites,
                });
            }
            return Ok(());
        }
        let t = &w.task;
        let unknown = |key: String, what: &'static str, name: &str, available: &[String]| {
            if available.iter().any(|a| a == name) {
                return Ok(());
            }
            Err(WorkflowError::UnknownName {
                at: self.origins.at(&key),
                what,
                name: name.to_string(),
                scene: scene.clone(),
                available: available.to_vec(),
            })
        };
        for site in t.tcp_sites.iter().flatten() {
            unknown("task.tcp_sites".into(), "site", site, &sites)?;
        }
        for (key, site) in [
            ("task.object_site", &t.object_site),
            ("task.goal_site", &t.goal_site),
        ] {
            if let Some(site) = site {
                unknown(key.into(), "site", site, &sites)?;
            }
        }
        let bodies = read(inspector.bodies(scene))?;
        for (key, body) in [
            ("task.fixture_body", &t.fixture_body),
            ("task.object_body", &t.object_body),
        ] {
            if let Some(body) = body {
                unknown(key.into(), "body", body, &bodies)?;
            }
        }
        let joints = read(inspector.joints(scene))?;
        let named_joints = [
            (
                "task.object_joint",
                t.object_joint.iter().collect::<Vec<_>>(),
            ),
            ("task.arm_joints", t.arm_joints.iter().flatten().collect()),
            (
                "task.finger_joints",
                t.finger_joints.iter().flatten().collect(),
            ),
        ];
        for (key, names) in named_joints {
            for joint in names {
                unknown(key.into(), "joint", joint, &joints)?;
            }
        }
        if let Some(names) = &t.finger_actuators {
            let actuators = read(inspector.actuators(scene))?;
            for actuator in names {
                unknown(
                    "task.finger_actuators".into(),
                    "actuator",
                    actuator,
                    &actuators,
                )?;
            }
        }
        Ok(())
    }
}
