//! `konstrukt steps`: automatic building steps for a model, written back as LDraw (or
//! a scene file), with how well they keep the building rules.

use crate::cli::StepsArgs;
use anyhow::{Context, Result};
use konstrukt_scene::{
    Assets, Document, Edit, Scene, Snapper, StepCheck, StepOptions, auto_steps_with, check_steps,
    check_writable, links, part_boxes,
};
use serde_json::json;

/// How long automatic steps took: the connection graph (the snapping graph, whose
/// collision shapes are most of it, and the links), then the order.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Timing {
    pub graph_ms: f64,
    pub order_ms: f64,
}

/// The scene with automatic steps, the check of its own steps before and of the new
/// ones, how long making them took, and how many nodes had
/// nothing to attach to when they came.
pub(crate) fn restep(
    scene: Scene,
    assets: &mut Assets,
    max_per_step: u32,
) -> Result<(Scene, StepCheck, StepCheck, Timing, usize)> {
    let start = std::time::Instant::now();
    let snapper = Snapper::new(&scene, assets)?;
    let boxes = part_boxes(&scene, assets);
    let pairs = links(&scene, &snapper, &boxes);
    let graph_ms = start.elapsed().as_secs_f64() * 1e3;
    let options = StepOptions {
        max_parts: max_per_step as usize,
        ..StepOptions::default()
    };
    let auto = auto_steps_with(&scene, &boxes, &pairs, &options);
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let timing = Timing {
        graph_ms,
        order_ms: ms - graph_ms,
    };
    let unattached = auto.unattached;
    let before = check_steps(&scene, &boxes, &pairs);
    let mut doc = Document::new(scene);
    doc.apply(
        Edit::SetSteps {
            parts: auto.parts,
            groups: auto.groups,
        },
        assets,
    )
    .context("setting the automatic steps")?;
    let scene = doc.into_scene();
    let after = check_steps(&scene, &boxes, &pairs);
    Ok((scene, before, after, timing, unattached))
}

/// `konstrukt steps MODEL -o OUT`: one JSON line with the steps made and their check.
pub fn steps(args: &StepsArgs) -> Result<()> {
    check_writable(&args.output)?;
    let (scene, mut assets) = crate::scene_cmds::open(&args.scene)?;
    let (scene, before, after, timing, unattached) = restep(scene, &mut assets, args.max_per_step)?;
    crate::scene_cmds::save(&scene, &args.output)?;
    crate::output::print_line(json!({
        "output": args.output.display().to_string(),
        "parts": scene.parts.len(),
        "steps": scene.step_count(None),
        "sub_assemblies": scene.groups.len(),
        "graph_ms": crate::bench::round3(timing.graph_ms),
        "order_ms": crate::bench::round3(timing.order_ms),
        "unattached": unattached,
        "check": check_json(&after),
        "check_before": check_json(&before),
    }))?;
    Ok(())
}

/// A [`StepCheck`] as JSON.
pub(crate) fn check_json(c: &StepCheck) -> serde_json::Value {
    json!({
        "nodes": c.nodes,
        "before_support": c.before_support,
        "floating": c.floating,
    })
}
