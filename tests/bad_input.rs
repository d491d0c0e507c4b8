//! The bad-input matrix: every command of the command line, and the editor's start,
//! against every kind of broken input it can be given (missing files, folders, empty
//! files, random bytes, truncated and wrong-typed scene files, a future version, scenes
//! whose part or texture files are gone, textures that are not images or are too
//! large, meshes above the triangle limit, non-finite transforms, output paths that are
//! folders or in missing folders).
//!
//! Each case must fail the one documented way: exit code 1, nothing on stdout, one line
//! on stderr that names the offending file, and every file in the test's folder left
//! exactly as it was: no partial output, no temporary file, the input untouched.

mod common;

use common::{data, failed_as_documented, ok, s, snapshot};
use konstrukt_testkit::Scratch;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// One broken input for a slot of a command line.
struct Bad {
    /// What is wrong, for the failure message.
    label: String,
    /// The file given on the command line.
    path: PathBuf,
    /// Words the error line must contain (file names, the problem).
    names: Vec<String>,
    /// Extra environment for the run.
    env: Vec<(&'static str, &'static str)>,
}

impl Bad {
    fn new(label: &str, path: PathBuf) -> Self {
        let name = file_name(&path);
        Self {
            label: label.into(),
            path,
            names: vec![name],
            env: Vec::new(),
        }
    }

    fn naming(mut self, words: &[&str]) -> Self {
        self.names.extend(words.iter().map(|w| w.to_string()));
        self
    }

    fn with_env(mut self, key: &'static str, value: &'static str) -> Self {
        self.env.push((key, value));
        self
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The test's folder: a valid scene (a cube, and a textured OBJ part on it), a valid
/// mesh, camera and texture, and the broken files the cases use.
struct Fixture {
    dir: Scratch,
    scene: PathBuf,
    scene_json: Value,
    obj: PathBuf,
    camera: PathBuf,
    texture: PathBuf,
}

impl Fixture {
    fn new(name: &str) -> Self {
        let dir = Scratch::new(name);
        let copy = |from: &str, to: &str| {
            std::fs::copy(data(from), dir.join(to)).expect("copy test data");
            dir.join(to)
        };
        let obj = copy("meshes/spot.obj", "spot.obj");
        let texture = copy("meshes/spot_texture.png", "spot.png");
        copy("meshes/teapot.obj", "teapot.obj");
        copy("bad/nan.obj", "nan-part.obj");
        let scene = dir.join("model.json");
        ok(&["new", "-o", s(&scene)]);
        ok(&["place", s(&scene), "--part", "cube", "-o", s(&scene)]);
        ok(&[
            "place",
            s(&scene),
            "--part",
            s(&obj),
            "--at",
            "0",
            "--texture",
            s(&texture),
            "-o",
            s(&scene),
        ]);
        let scene_json: Value =
            serde_json::from_str(&std::fs::read_to_string(&scene).expect("read scene"))
                .expect("scene JSON");
        let camera = dir.join("camera.json");
        std::fs::write(
            &camera,
            json!({
                "eye": [0.0, 0.5, 3.0], "target": [0.0, 0.3, 0.0], "up": [0.0, 1.0, 0.0],
                "vfov_deg": 45.0, "width": 32, "height": 24, "near": 0.01, "far": 100.0,
                "light": [2.0, 3.0, 2.0], "ambient": 0.15
            })
            .to_string(),
        )
        .expect("camera");
        std::fs::create_dir_all(dir.join("out")).expect("out folder");
        Self {
            dir,
            scene,
            scene_json,
            obj,
            camera,
            texture,
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, bytes).expect("write fixture");
        p
    }

    fn folder(&self, name: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::create_dir_all(&p).expect("folder fixture");
        p
    }

    /// A scene file: the valid one with `change` applied to its JSON.
    fn scene_with(&self, name: &str, change: impl FnOnce(&mut Value)) -> PathBuf {
        let mut v = self.scene_json.clone();
        change(&mut v);
        self.write(name, serde_json::to_string_pretty(&v).expect("JSON"))
    }

    /// Files that are broken for every loader alike.
    fn generic(&self, ext: &str) -> Vec<Bad> {
        let random: Vec<u8> = (0u32..4096)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        vec![
            Bad::new("a missing file", self.path(&format!("missing.{ext}")))
                .naming(&["no such file"]),
            Bad::new("a folder", self.folder(&format!("folder.{ext}"))).naming(&["directory"]),
            Bad::new("an empty file", self.write(&format!("empty.{ext}"), b"")),
            Bad::new(
                "random bytes",
                self.write(&format!("random.{ext}"), &random),
            ),
        ]
    }

    fn bad_meshes(&self) -> Vec<Bad> {
        let mut out = self.generic("obj");
        for (file, problem) in [
            ("binary.obj", "not a text file"),
            ("nan.obj", "line"),
            ("inf.obj", "line"),
            ("beyond_f32.obj", "line"),
            ("bad_number.obj", "line"),
            ("index_zero.obj", "line"),
            ("index_out_of_range.obj", "line"),
            ("negative_out_of_range.obj", "line"),
            ("no_triangles.obj", "no triangles"),
        ] {
            let p = self.path(file);
            std::fs::copy(data(&format!("bad/{file}")), &p).expect("copy bad mesh");
            out.push(Bad::new(file, p).naming(&[problem]));
        }
        out.push(
            Bad::new("a mesh above the triangle limit", self.path("teapot.obj"))
                .naming(&["6000"])
                .with_env("KONSTRUKT_MAX_TRIANGLES", "6000"),
        );
        out
    }

    fn bad_textures(&self) -> Vec<Bad> {
        let mut out = self.generic("png");
        out.push(
            Bad::new("a text file", self.write("notes.png", "not an image\n"))
                .naming(&["not a readable"]),
        );
        let png = std::fs::read(&self.texture).expect("texture");
        out.push(Bad::new(
            "a truncated image",
            self.write("truncated.png", &png[..png.len() / 2]),
        ));
        let huge = self.path("huge.png");
        image::RgbImage::new(8193, 2)
            .save(&huge)
            .expect("write a huge image");
        out.push(Bad::new("an image above the size limit", huge).naming(&["8193", "8192"]));
        out
    }

    fn bad_cameras(&self) -> Vec<Bad> {
        let mut out = self.generic("json");
        let text = std::fs::read_to_string(&self.camera).expect("camera");
        out.push(Bad::new(
            "a truncated camera",
            self.write("camera-cut.json", &text[..text.len() / 2]),
        ));
        out.push(Bad::new(
            "a camera with a wrong-typed value",
            self.write(
                "camera-typed.json",
                text.replace("\"width\":32", "\"width\":\"wide\""),
            ),
        ));
        // look_at has no sideways direction for these: they once panicked.
        out.push(
            Bad::new(
                "a camera whose up is the view direction",
                self.write(
                    "camera-up-along.json",
                    text.replace("\"up\":[0.0,1.0,0.0]", "\"up\":[0.0,-0.2,-3.0]"),
                ),
            )
            .naming(&["up"]),
        );
        out.push(
            Bad::new(
                "a camera whose up is zero",
                self.write(
                    "camera-up-zero.json",
                    text.replace("\"up\":[0.0,1.0,0.0]", "\"up\":[0.0,0.0,0.0]"),
                ),
            )
            .naming(&["up"]),
        );
        out
    }

    fn bad_scenes(&self) -> Vec<Bad> {
        let mut out = self.generic("json");
        let text = std::fs::read_to_string(&self.scene).expect("scene");
        out.push(Bad::new(
            "a file that is not UTF-8",
            self.write("latin1.json", b"{\"version\": 1, \"name\": \"K\xf6nig\"}"),
        ));
        out.push(Bad::new(
            "a truncated scene",
            self.write("truncated.json", &text[..text.len() / 2]),
        ));
        out.push(Bad::new(
            "JSON that is not a scene",
            self.write("list.json", "[1, 2, 3]"),
        ));
        out.push(
            Bad::new(
                "no version",
                self.scene_with("noversion.json", |v| {
                    v.as_object_mut().expect("object").remove("version");
                }),
            )
            .naming(&["version"]),
        );
        out.push(
            Bad::new(
                "a future version",
                self.scene_with("future.json", |v| v["version"] = json!(2)),
            )
            .naming(&["version 2", "newer"]),
        );
        out.push(Bad::new(
            "version zero",
            self.scene_with("v0.json", |v| v["version"] = json!(0)),
        ));
        out.push(Bad::new(
            "a wrong-typed version",
            self.scene_with("vtext.json", |v| v["version"] = json!("one")),
        ));
        for (name, label, change) in wrong_values() {
            out.push(Bad::new(label, self.scene_with(name, change)));
        }
        for (name, file, label, limit) in [
            (
                "gone-part.json",
                "gone.obj",
                "a part whose OBJ file is gone",
                None,
            ),
            (
                "broken-part.json",
                "nan-part.obj",
                "a part whose OBJ file is broken",
                None,
            ),
            (
                "big-part.json",
                "teapot.obj",
                "a part above the triangle limit",
                Some("6000"),
            ),
        ] {
            let mut bad = Bad::new(
                label,
                self.scene_with(name, |v| v["parts"][1]["source"] = json!({ "file": file })),
            )
            .naming(&[file]);
            if let Some(limit) = limit {
                bad = bad
                    .naming(&[limit])
                    .with_env("KONSTRUKT_MAX_TRIANGLES", limit);
            }
            out.push(bad);
        }
        self.write("notes.txt", "not an image\n");
        image::RgbImage::new(2, 9000)
            .save(self.path("tall.png"))
            .expect("write a huge image");
        for (name, texture, problem) in [
            ("gone-texture.json", "gone.png", "no such file"),
            ("text-texture.json", "notes.txt", "not a readable"),
            ("huge-texture.json", "tall.png", "9000"),
        ] {
            out.push(
                Bad::new(
                    &format!("a texture: {problem}"),
                    self.scene_with(name, |v| {
                        v["parts"][1]["material"]["texture"] = json!(texture);
                    }),
                )
                .naming(&[texture, problem]),
            );
        }
        out
    }

    /// The command lines that read a scene, with `scene` in its place.
    fn scene_commands(&self, scene: &Path) -> Vec<Vec<String>> {
        let out = |name: &str| s(&self.path("out").join(name)).to_string();
        let sc = s(scene).to_string();
        let render = |mode: &str| {
            strings(&[
                "render",
                &sc,
                "--mode",
                mode,
                "--width",
                "32",
                "--height",
                "24",
                "-o",
                &out("r.png"),
            ])
        };
        vec![
            render("raster"),
            render("trace"),
            strings(&["phantoms", &sc, "--part", "cube"]),
            strings(&["place", &sc, "--part", "cube", "--at", "0", "-o", &sc]),
            strings(&[
                "place",
                &sc,
                "--part",
                "cube",
                "--at",
                "0",
                "-o",
                &out("p.json"),
            ]),
            strings(&["check", &sc]),
            strings(&["export", &sc, "-o", &out("e.obj")]),
            // The editor opens its scene before it looks for a display.
            strings(&[&sc]),
        ]
    }

    fn mesh_commands(&self, mesh: &Path) -> Vec<Vec<String>> {
        let m = s(mesh).to_string();
        let sc = s(&self.scene).to_string();
        let cam = s(&self.camera).to_string();
        let bench = |task: &str| {
            strings(&[
                "bench", task, "--obj", &m, "--camera", &cam, "--frames", "1",
            ])
        };
        vec![
            strings(&["inspect", &m]),
            bench("raster"),
            bench("trace"),
            strings(&["phantoms", &sc, "--part", &m]),
            strings(&["place", &sc, "--part", &m, "--at", "0", "-o", &sc]),
        ]
    }

    fn texture_commands(&self, texture: &Path) -> Vec<Vec<String>> {
        let sc = s(&self.scene).to_string();
        let t = s(texture).to_string();
        vec![strings(&[
            "place",
            &sc,
            "--part",
            "cube",
            "--at",
            "0",
            "--texture",
            &t,
            "-o",
            &sc,
        ])]
    }

    fn camera_commands(&self, camera: &Path) -> Vec<Vec<String>> {
        let obj = s(&self.obj).to_string();
        let c = s(camera).to_string();
        ["raster", "trace"]
            .iter()
            .map(|task| {
                strings(&[
                    "bench", task, "--obj", &obj, "--camera", &c, "--frames", "1",
                ])
            })
            .collect()
    }

    /// Every command that writes a file, with `output` as the file it writes.
    fn output_commands(&self, output: &Path) -> Vec<Vec<String>> {
        let o = s(output).to_string();
        let sc = s(&self.scene).to_string();
        let obj = s(&self.obj).to_string();
        let cam = s(&self.camera).to_string();
        let render = |mode: &str| {
            strings(&[
                "render", &sc, "--mode", mode, "--width", "32", "--height", "24", "-o", &o,
            ])
        };
        let bench = |task: &str| {
            strings(&[
                "bench", task, "--obj", &obj, "--camera", &cam, "--frames", "1", "--out", &o,
            ])
        };
        vec![
            render("raster"),
            render("trace"),
            bench("raster"),
            bench("trace"),
            strings(&["new", "-o", &o]),
            strings(&["place", &sc, "--part", "cube", "--at", "0", "-o", &o]),
            strings(&["export", &sc, "-o", &o]),
        ]
    }

    /// Runs every command line of `commands(bad)` for every bad input, and checks each
    /// failed the documented way without touching a file. Returns how many ran.
    fn check_all(
        &self,
        bad: Vec<Bad>,
        commands: impl Fn(&Self, &Path) -> Vec<Vec<String>>,
    ) -> usize {
        let mut ran = 0;
        for b in bad {
            for args in commands(self, &b.path) {
                let what = format!(
                    "{} ({}): konstrukt {}",
                    b.label,
                    file_name(&b.path),
                    args.join(" ")
                );
                let before = snapshot(&self.dir);
                let mut cmd = common::command(&args);
                for (k, v) in &b.env {
                    cmd.env(k, v);
                }
                let out = cmd.output().expect("the binary runs");
                let line = failed_as_documented(&what, &out);
                for name in &b.names {
                    assert!(
                        line.contains(name.as_str()),
                        "{what}: the line should say `{name}`: {line}"
                    );
                }
                let after = snapshot(&self.dir);
                assert!(
                    before == after,
                    "{what}: files changed: {:?}",
                    changed_files(&before, &after)
                );
                ran += 1;
            }
        }
        eprintln!("{ran} runs failed as documented");
        ran
    }
}

type Change = fn(&mut Value);

/// Well-formed JSON with a wrong-typed or out-of-range value.
fn wrong_values() -> Vec<(&'static str, &'static str, Change)> {
    vec![
        ("ambient-text.json", "a text ambient", |v| {
            v["ambient"] = json!("bright")
        }),
        ("ambient-range.json", "ambient out of range", |v| {
            v["ambient"] = json!(7)
        }),
        ("parts-object.json", "parts as an object", |v| {
            v["parts"] = json!({"a": 1})
        }),
        ("id-negative.json", "a negative id", |v| {
            v["parts"][0]["id"] = json!(-1)
        }),
        ("id-duplicate.json", "two parts with one id", |v| {
            v["parts"][1]["id"] = v["parts"][0]["id"].clone()
        }),
        ("unknown-part.json", "an unknown standard part", |v| {
            v["parts"][0]["source"] = json!({"standard": "dodecahedron"})
        }),
        ("translation-text.json", "a text translation", |v| {
            v["parts"][0]["transform"]["translation"] = json!("here")
        }),
        (
            "translation-short.json",
            "a translation of two numbers",
            |v| v["parts"][0]["transform"]["translation"] = json!([1.0, 2.0]),
        ),
        ("translation-null.json", "a null in a translation", |v| {
            v["parts"][0]["transform"]["translation"] = json!([1.0, null, 0.0])
        }),
        ("translation-inf.json", "an infinite translation", |v| {
            // Beyond f32: it would be read as infinity.
            v["parts"][0]["transform"]["translation"] = json!([1e300, 0.0, 0.0])
        }),
        ("scale-zero.json", "a zero scale", |v| {
            v["parts"][0]["transform"]["scale"] = json!([0.0, 1.0, 1.0])
        }),
        ("rotation-zero.json", "a zero rotation quaternion", |v| {
            v["parts"][0]["transform"]["rotation"] = json!([0.0, 0.0, 0.0, 0.0])
        }),
        ("reflect-range.json", "reflectivity above 1", |v| {
            v["parts"][0]["material"]["reflectivity"] = json!(2.0)
        }),
        ("light-inf.json", "an infinite light", |v| {
            v["lights"][0]["position"] = json!([0.0, 1e39, 0.0])
        }),
        ("camera-text.json", "a text camera", |v| {
            v["camera"] = json!("front")
        }),
        (
            "connection-gone.json",
            "a connection to a missing part",
            |v| v["connections"][0]["parent"] = json!(99),
        ),
        ("unknown-field.json", "an unknown field", |v| {
            v["colour"] = json!("red")
        }),
    ]
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|a| a.to_string()).collect()
}

fn changed_files(
    before: &std::collections::BTreeMap<PathBuf, (Vec<u8>, std::time::SystemTime)>,
    after: &std::collections::BTreeMap<PathBuf, (Vec<u8>, std::time::SystemTime)>,
) -> Vec<PathBuf> {
    let mut keys: Vec<&PathBuf> = before.keys().chain(after.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| before.get(*k) != after.get(*k))
        .cloned()
        .collect()
}

type Commands = fn(&Fixture, &Path) -> Vec<Vec<String>>;

/// One slot of the matrix: every broken input `bad` gives, under every command line of
/// `commands`, in a fresh fixture. There must be at least `min_cases` inputs.
fn slot(name: &str, bad: fn(&Fixture) -> Vec<Bad>, commands: Commands, min_cases: usize) {
    let f = Fixture::new(name);
    let bad = bad(&f);
    let cases = bad.len();
    let per_case = commands(&f, &f.scene).len();
    let ran = f.check_all(bad, commands);
    assert!(
        cases >= min_cases && ran == cases * per_case,
        "{name}: {cases} inputs × {per_case} command lines, {ran} runs"
    );
}

#[test]
fn every_command_refuses_every_broken_scene() {
    slot(
        "bad-scenes",
        Fixture::bad_scenes,
        Fixture::scene_commands,
        34,
    );
}

#[test]
fn every_command_refuses_every_broken_mesh() {
    slot(
        "bad-meshes",
        Fixture::bad_meshes,
        Fixture::mesh_commands,
        14,
    );
}

#[test]
fn every_command_refuses_every_broken_texture() {
    slot(
        "bad-textures",
        Fixture::bad_textures,
        Fixture::texture_commands,
        7,
    );
}

#[test]
fn every_command_refuses_every_broken_camera_file() {
    slot(
        "bad-cameras",
        Fixture::bad_cameras,
        Fixture::camera_commands,
        5,
    );
}

#[test]
fn outputs_that_are_folders_or_in_missing_folders_are_refused() {
    let f = Fixture::new("bad-outputs");
    let bad = vec![
        Bad::new("an output that is a folder", f.folder("taken.png")).naming(&["directory"]),
        Bad::new(
            "an output in a missing folder",
            f.path("nowhere").join("out.png"),
        )
        .naming(&["nowhere", "does not exist"]),
    ];
    let ran = f.check_all(bad, Fixture::output_commands);
    assert_eq!(ran, 14);
}

#[test]
fn the_fixture_itself_is_good() {
    // The matrix means something only if the same commands succeed on good inputs.
    let f = Fixture::new("good");
    let out = f.path("out");
    for args in f.scene_commands(&f.scene) {
        if args.len() == 1 {
            continue; // the editor needs a display; window.sh runs it
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        ok(&args);
    }
    let obj = f.obj.clone();
    for args in f.mesh_commands(&obj) {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        ok(&args);
    }
    for args in f
        .texture_commands(&f.texture)
        .into_iter()
        .chain(f.camera_commands(&f.camera))
    {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        ok(&args);
    }
    for args in f.output_commands(&out.join("fresh.png")) {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        ok(&args);
    }
    // Without a display the editor says so with exit code 2, after opening the scene.
    let run = common::command([s(&f.scene)]).output().expect("runs");
    assert_eq!(
        run.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}
