//! The scene subcommands (`new`, `phantoms`, `place`, `check`, `export`) and the scene
//! `konstrukt render` draws: glue between the command line and `konstrukt-scene`.

use crate::cli::{BenchArgs, NewPartArgs, PhantomArgs, PlaceArgs};
use anyhow::{Context, Result, anyhow, bail, ensure};
use konstrukt_math::glam::Vec3;
use konstrukt_math::{Color, Transform};
use konstrukt_mesh::StandardPart;
use konstrukt_scene::{
    Assets, Document, Edit, Material, NewPart, PartFormat, PartSource, Phantom, RenderScene, Scene,
    Snapper, check_writable,
};
use serde_json::json;
use std::path::{Path, PathBuf};

/// A cache that finds the standard parts and resolves relative paths against the scene
/// file's folder.
fn assets_for(scene: Option<&Path>) -> Result<Assets> {
    let mut assets = Assets::new(crate::parts::parts_dir()?);
    if let Some(dir) = scene.and_then(Path::parent) {
        assets.set_base_dir(dir);
    }
    Ok(assets)
}

/// A part of a scene file whose mesh or texture could not be loaded: the scene, the
/// part, and (as its source) the file's own error.
#[derive(Debug)]
pub struct ScenePartError {
    /// The scene file.
    pub scene: PathBuf,
    /// The part's id.
    pub id: konstrukt_scene::PartId,
    /// The part's name.
    pub name: String,
    /// Why its file could not be loaded.
    pub source: konstrukt_scene::AssetError,
}

impl std::fmt::Display for ScenePartError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (scene, id, name) = (self.scene.display(), self.id, &self.name);
        write!(f, "{scene}: part {id} (`{name}`)")
    }
}

impl std::error::Error for ScenePartError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// Loads every part's mesh and texture now, so that a scene with a missing part file
/// fails with one line naming the scene, the part and the file.
fn load_assets(scene: &Scene, path: &Path, assets: &mut Assets) -> Result<()> {
    for part in &scene.parts {
        let error = |source: konstrukt_scene::AssetError| ScenePartError {
            scene: path.into(),
            id: part.id,
            name: part.name.clone(),
            source,
        };
        assets.mesh(&part.source).map_err(|e| error(e.into()))?;
        if let Some(t) = &part.material.texture {
            assets.texture(t).map_err(|e| error(e.into()))?;
        }
    }
    Ok(())
}

/// Whether `path` names an LDraw file (`.ldr`, `.mpd`, `.dat`) rather than a scene.
pub(crate) fn is_ldraw_file(path: &Path) -> bool {
    PartFormat::from_path(path) == Some(PartFormat::Ldraw)
}

/// Reads a scene file, or an LDraw model, and everything it names (the editor opens
/// files this way too). A model's warnings and missing parts are printed as warning
/// lines on stderr and returned.
pub(crate) fn open(path: &Path) -> Result<(Scene, Assets)> {
    let (scene, assets, _) = open_reporting(path)?;
    Ok((scene, assets))
}

/// What opening a model warned about: the files it names that are not there, and the
/// first of its other warnings (one line each, English, as the library words them).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct OpenWarnings {
    /// The model, as shown to the user.
    pub path: String,
    /// Files the model names that were not found (drawn as markers).
    pub missing: Vec<String>,
    /// The first [`OpenWarnings::SHOWN`] other warnings.
    pub warnings: Vec<String>,
    /// How many more there were.
    pub more: usize,
}

impl OpenWarnings {
    /// How many warnings are kept as text.
    pub const SHOWN: usize = 10;

    /// The warnings as lines in English (what the command line prints).
    pub fn lines(&self) -> Vec<String> {
        let mut lines = Vec::new();
        if !self.missing.is_empty() {
            lines.push(format!(
                "{}: {} {} not found (shown as markers): {}",
                self.path,
                self.missing.len(),
                if self.missing.len() == 1 {
                    "file was"
                } else {
                    "files were"
                },
                self.missing.join(", ")
            ));
        }
        lines.extend(self.warnings.iter().cloned());
        if self.more > 0 {
            lines.push(format!("{}: and {} more warnings", self.path, self.more));
        }
        lines
    }
}

/// [`open`], returning what it warned about.
pub(crate) fn open_reporting(path: &Path) -> Result<(Scene, Assets, OpenWarnings)> {
    let mut assets = assets_for(Some(path))?;
    if is_ldraw_file(path) {
        let lib = crate::library::library()?;
        assets.set_library(lib.clone());
        let model = lib.load_model(path, &konstrukt_ldraw::Limits::from_env())?;
        let (scene, report) = Scene::from_ldraw(&model, &mut assets);
        let warned = OpenWarnings {
            path: path.display().to_string(),
            missing: report.missing.clone(),
            warnings: report
                .warnings
                .iter()
                .take(OpenWarnings::SHOWN)
                .cloned()
                .collect(),
            more: report.warnings.len().saturating_sub(OpenWarnings::SHOWN),
        };
        for line in &warned.lines() {
            eprintln!("konstrukt: warning: {}", konstrukt_mesh::one_line(line));
        }
        return Ok((scene, assets, warned));
    }
    let scene = Scene::load(path)?;
    if scene
        .parts
        .iter()
        .any(|p| matches!(p.source, PartSource::Ldraw(_)))
    {
        assets.set_library(crate::library::library()?);
    }
    load_assets(&scene, path, &mut assets)?;
    Ok((scene, assets, OpenWarnings::default()))
}

/// Writes `scene` to `path`: as LDraw for `.ldr`/`.mpd`, otherwise as a scene file.
/// Both are written atomically.
pub(crate) fn save(scene: &Scene, path: &Path) -> Result<()> {
    if is_ldraw_file(path) {
        check_writable(path)?;
        let text = scene.to_ldraw(path)?;
        konstrukt_scene::write_atomic(path, text.as_bytes())?;
    } else {
        scene.save(path)?;
    }
    Ok(())
}

/// Three numbers `X,Y,Z`, or with `single` one number for all three.
fn parse_vec3(option: &str, text: &str, single: bool) -> Result<Vec3> {
    let nums: Vec<f32> = text
        .split(',')
        .map(|s| s.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow!("{option} `{text}`: expected numbers like X,Y,Z"))?;
    let v = match nums[..] {
        [s] if single => Vec3::splat(s),
        [x, y, z] => Vec3::new(x, y, z),
        _ if single => bail!("{option} `{text}`: expected one number or three (X,Y,Z)"),
        _ => bail!("{option} `{text}`: expected three numbers X,Y,Z"),
    };
    ensure!(v.is_finite(), "{option} `{text}`: numbers must be finite");
    Ok(v)
}

/// The part a `phantoms` or `place` command adds.
fn new_part(args: &NewPartArgs) -> Result<NewPart> {
    let path = Path::new(&args.part);
    let source = match StandardPart::from_name(&args.part) {
        Some(p) => PartSource::Standard(p),
        // A library name (`3001.dat`) rather than a file here.
        None if is_ldraw_file(path) && !path.exists() => {
            let lib = crate::library::library()?;
            ensure!(
                lib.find(&args.part).is_some(),
                "--part `{}`: no such part in the LDraw library {}",
                args.part,
                lib.root().display()
            );
            PartSource::ldraw(args.part.clone(), 16)
        }
        None => {
            let path = PathBuf::from(&args.part);
            ensure!(
                PartFormat::from_path(&path).is_some() || path.exists(),
                "--part `{}`: not a standard part (cube, cylinder, pyramid, cone, sphere) nor a part file ({})",
                args.part,
                PartFormat::supported()
            );
            PartSource::File(std::path::absolute(&path).unwrap_or(path))
        }
    };
    let degrees = match &args.rotate {
        Some(r) => parse_vec3("--rotate", r, false)?,
        None => Vec3::ZERO,
    };
    let scale = match &args.scale {
        Some(s) => parse_vec3("--scale", s, true)?,
        None => Vec3::ONE,
    };
    ensure!(
        scale.cmpgt(Vec3::ZERO).all(),
        "--scale `{}`: every factor must be greater than 0",
        args.scale.as_deref().unwrap_or_default()
    );
    let rotation = Transform::from_euler_degrees(Vec3::ZERO, degrees, Vec3::ONE).rotation;
    Ok(NewPart {
        source,
        rotation,
        scale,
    })
}

fn phantom_json(p: &Phantom) -> serde_json::Value {
    json!({
        "index": p.index,
        "parent": p.parent,
        "translation": p.transform.translation.to_array(),
        "rotation": p.transform.rotation.to_array(),
    })
}

/// The phantoms of `new` in `scene`, with the new part's mesh loaded first so that a
/// missing part file is reported as such.
fn phantoms_of(
    scene: &Scene,
    assets: &mut Assets,
    new: &NewPart,
    orient: konstrukt_scene::Orient,
) -> Result<Vec<Phantom>> {
    if matches!(new.source, PartSource::Ldraw(_)) && assets.library().is_none() {
        assets.set_library(crate::library::library()?);
    }
    assets.mesh(&new.source)?;
    Ok(Snapper::new(scene, assets)?.phantoms_in(assets, new, orient)?)
}

/// `konstrukt new`.
pub fn new(output: &Path) -> Result<()> {
    check_writable(output)?;
    let name = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "Untitled".into());
    Scene {
        name,
        ..Scene::default()
    }
    .save(output)?;
    Ok(())
}

/// `konstrukt phantoms`.
pub fn phantoms(args: &PhantomArgs) -> Result<()> {
    let new = new_part(&args.part)?;
    let (scene, mut assets) = open(&args.scene)?;
    let list = phantoms_of(&scene, &mut assets, &new, args.part.orient.orient())?;
    let list: Vec<_> = list.iter().map(phantom_json).collect();
    crate::output::print_line(json!({ "phantoms": list }))?;
    Ok(())
}

/// `konstrukt place`.
pub fn place(args: &PlaceArgs) -> Result<()> {
    check_writable(&args.output)?;
    let mut new = new_part(&args.part)?;
    let (scene, mut assets) = open(&args.scene)?;
    let mut ldraw_material = None;
    if let PartSource::Ldraw(p) = &mut new.source {
        if assets.library().is_none() {
            assets.set_library(crate::library::library()?);
        }
        p.color = match &args.color {
            None => 7,
            Some(c) => match (Color::from_hex(c), konstrukt_ldraw::parse_color(c)) {
                (Some(rgb), _) => konstrukt_scene::direct_color_code(rgb),
                (None, Some(code)) => code,
                (None, None) => {
                    bail!("--color `{c}`: expected an LDraw colour code (4 is red) or #RRGGBB")
                }
            },
        };
        ldraw_material = Some(assets.ldraw_material(p.color));
    }
    let color = match &args.color {
        _ if ldraw_material.is_some() => Material::default().color,
        Some(c) => Color::from_hex(c)
            .ok_or_else(|| anyhow!("--color `{c}`: expected a colour as #RRGGBB"))?,
        None => Material::default().color,
    };
    let texture = match &args.texture {
        Some(t) => {
            let abs = std::path::absolute(t).unwrap_or_else(|_| t.clone());
            assets.texture(&abs)?;
            Some(abs)
        }
        None => None,
    };
    let material = match ldraw_material {
        Some(m) => Material { texture, ..m },
        None => Material {
            color,
            texture,
            ..Material::default()
        },
    };
    let list = phantoms_of(&scene, &mut assets, &new, args.part.orient.orient())?;
    let name = |n: &NewPart| match &n.source {
        PartSource::Standard(p) => p.name().to_string(),
        PartSource::File(f) => f.display().to_string(),
        PartSource::Ldraw(p) => p.name.clone(),
    };
    let phantom = if scene.parts.is_empty() {
        ensure!(
            args.at.is_none(),
            "{}: the scene is empty, so the first part goes to the origin: leave out --at",
            args.scene.display()
        );
        None
    } else {
        let n = list.len();
        ensure!(
            n > 0,
            "{}: the {} fits nowhere: it has no phantoms in this scene",
            args.scene.display(),
            name(&new)
        );
        let k = args.at.ok_or_else(|| {
            anyhow!(
                "{}: --at K is needed: the {} has {n} phantoms here (K from 0 to {}; `konstrukt phantoms` lists them)",
                args.scene.display(),
                name(&new),
                n - 1
            )
        })?;
        Some(list.get(k).ok_or_else(|| {
            anyhow!(
                "{}: there is no phantom {k}: the {} has {n} phantoms here (K from 0 to {})",
                args.scene.display(),
                name(&new),
                n - 1
            )
        })?)
    };
    let mut doc = Document::new(scene);
    let id = doc
        .apply(Edit::place(&new, phantom, material), &mut assets)
        .with_context(|| args.scene.display().to_string())?
        .context("placing added no part")?;
    let scene = doc.into_scene();
    save(&scene, &args.output)?;
    let part = scene.part(id).context("the placed part is missing")?;
    crate::output::print_line(json!({ "id": id, "name": part.name }))?;
    Ok(())
}

/// `konstrukt check`: overlapping pairs and floating parts. In a scene with LDraw
/// parts, parts hold each other by their engaged connectors (studs in sockets) as well
/// as by recorded connections, and `floating` is every part outside the largest group
/// so held (a model's first part need not be its base); `connections` counts the pairs
/// of parts held by engaged connectors. Elsewhere `floating` is every part not held,
/// through any chain, to the first part.
pub fn check(path: &Path) -> Result<()> {
    let (scene, mut assets) = open(path)?;
    let snap = Snapper::new(&scene, &mut assets)?;
    let overlaps: Vec<[u32; 2]> = snap.overlaps().into_iter().map(|(a, b)| [a, b]).collect();
    let ldraw = scene
        .parts
        .iter()
        .any(|p| matches!(p.source, PartSource::Ldraw(_)));
    let line = if ldraw {
        json!({
            "parts": scene.parts.len(),
            "overlaps": overlaps,
            "floating": snap.outside_largest_group(),
            "connections": snap.stud_links().len(),
        })
    } else {
        json!({
            "parts": scene.parts.len(),
            "overlaps": overlaps,
            "floating": snap.floating(),
        })
    };
    crate::output::print_line(line)?;
    Ok(())
}

/// `konstrukt bench phantoms SCENE --part PART`: the scene (or model) is opened and its
/// snapping graph built once, untimed; then the graph's build (`graph_ms`, a few times)
/// and the part's phantoms (`--frames` times) are timed. One JSON line.
pub fn bench_phantoms(args: &BenchArgs) -> Result<()> {
    let scene_path = crate::bench::required(&args.scene, "SCENE")?;
    let part = args
        .part
        .clone()
        .context("--part is needed for the phantoms benchmark")?;
    let new = new_part(&NewPartArgs {
        part,
        rotate: args.rotate.clone(),
        scale: None,
        orient: args.orient,
    })?;
    let (scene, mut assets) = open(scene_path)?;
    // Warm every cache (meshes, colliders, connectors) and check the part loads.
    let orient = args.orient.orient();
    let _ = phantoms_of(&scene, &mut assets, &new, orient)?;
    let mut graph = Vec::new();
    let mut snap = Snapper::new(&scene, &mut assets)?;
    for _ in 0..args.frames.clamp(1, 5) {
        let t = std::time::Instant::now();
        snap = Snapper::new(&scene, &mut assets)?;
        graph.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let mut times = Vec::with_capacity(args.frames as usize);
    let mut count = 0;
    for _ in 0..args.frames {
        let t = std::time::Instant::now();
        let list = snap.phantoms_in(&mut assets, &new, orient)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        count = list.len();
    }
    let (median, min) = crate::bench::median_min(&times);
    let (graph_median, _) = crate::bench::median_min(&graph);
    crate::output::print_line(json!({
        "task": "phantoms",
        "scene": scene_path.display().to_string(),
        "part": args.part,
        "parts": scene.parts.len(),
        "frames": args.frames,
        "median_ms": crate::bench::round3(median),
        "min_ms": crate::bench::round3(min),
        "phantoms": count,
        "graph_ms": crate::bench::round3(graph_median),
        "stud_pairs": snap.engaged_pairs(),
        "connections": snap.stud_links().len(),
    }))?;
    Ok(())
}

/// `konstrukt export`: OBJ, or LDraw for `.ldr`/`.mpd`.
pub fn export(path: &Path, output: &Path) -> Result<()> {
    check_writable(output)?;
    let (scene, mut assets) = open(path)?;
    if is_ldraw_file(output) {
        let text = scene.to_ldraw(output)?;
        konstrukt_scene::write_atomic(output, text.as_bytes())?;
        crate::output::print_line(
            json!({ "ldraw": output.display().to_string(), "parts": scene.parts.len() }),
        )?;
        return Ok(());
    }
    let stats = scene.export_obj(&mut assets, output)?;
    let line = json!({
        "obj": output.display().to_string(),
        "mtl": stats.mtl.display().to_string(),
        "parts": stats.parts,
        "triangles": stats.triangles,
        "materials": stats.materials,
    });
    crate::output::print_line(line)?;
    Ok(())
}

/// The scene `konstrukt render` draws: a scene file, or the built-in demo model,
/// with every mesh and texture resolved.
/// An LDraw model is framed for a picture of `aspect` (width / height).
pub fn load_render_scene(
    scene: Option<&Path>,
    demo: Option<crate::cli::Demo>,
    aspect: f32,
) -> Result<RenderScene> {
    let (scene, mut assets, path) = if let Some(demo) = demo {
        let mut assets = assets_for(None)?;
        let scene = crate::demo::scene(demo, &mut assets)?;
        (scene, assets, PathBuf::from("the demo"))
    } else {
        let path = scene.context("a scene file or --demo is needed")?;
        let (scene, assets) = open(path)?;
        (scene, assets, path.to_path_buf())
    };
    let mut rs =
        RenderScene::from_scene(&scene, &mut assets).with_context(|| path.display().to_string())?;
    if scene.ldraw.is_some() {
        // Frame the model for this picture: the corners of every part's box.
        rs.frame(aspect);
    }
    Ok(rs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_parse_or_say_why_not() {
        assert_eq!(
            parse_vec3("--scale", "2", true).expect("one"),
            Vec3::splat(2.0)
        );
        assert_eq!(
            parse_vec3("--rotate", "0, 90,-45", false).expect("three"),
            Vec3::new(0.0, 90.0, -45.0)
        );
        let e = parse_vec3("--rotate", "1,2", false).expect_err("two");
        assert!(e.to_string().contains("three numbers"), "{e}");
        let e = parse_vec3("--scale", "x", true).expect_err("word");
        assert!(e.to_string().contains("--scale `x`"), "{e}");
        assert!(parse_vec3("--scale", "inf", true).is_err());
        assert!(parse_vec3("--scale", "NaN", true).is_err());
    }
}
