//! The examples' headless modes, run as a user would run them, their images decoded and
//! checked pixel by pixel.

use std::{path::PathBuf, process::Command};

/// An 8-bit sRGB image decoded from a PNG.
struct Picture {
    width: u32,
    height: u32,
    rgb: Vec<[u8; 3]>,
}

impl Picture {
    fn decode(bytes: &[u8], what: &str) -> Self {
        let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        decoder.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = decoder
            .read_info()
            .unwrap_or_else(|e| panic!("{what}: not a PNG: {e}"));
        let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader
            .next_frame(&mut buffer)
            .unwrap_or_else(|e| panic!("{what}: bad PNG data: {e}"));
        let channels = info.color_type.samples();
        assert!(channels >= 3, "{what}: {:?}, not colour", info.color_type);
        let rgb = buffer[..info.buffer_size()]
            .chunks_exact(channels)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        Self {
            width: info.width,
            height: info.height,
            rgb,
        }
    }

    /// The columns `x0..x0 + width` of every row.
    fn crop(&self, x0: u32, width: u32) -> Self {
        let rgb = (0..self.height)
            .flat_map(|y| {
                let start = (y * self.width + x0) as usize;
                self.rgb[start..start + width as usize].iter().copied()
            })
            .collect();
        Self {
            width,
            height: self.height,
            rgb,
        }
    }
}

/// Sum of the three channels, 0..=765: a brightness in sRGB levels.
fn level(p: [u8; 3]) -> i32 {
    p.iter().map(|&c| c as i32).sum()
}

/// Bevy's deband dither moves each channel by up to one level, and rounding one more: two
/// renders of the same light may differ by this much per channel, 6 in [`level`].
const ROUNDING: i32 = 6;

/// Fails unless `picture` shows a lit scene rather than a blank, black or one-colour
/// image: the showcase's albedos (0.25 to 0.8 per channel) under sun and shade span
/// hundreds of levels, while a blank image spreads over no more than [`ROUNDING`]. The
/// 5th to 95th percentile spread must exceed 10 × that.
fn assert_shows_a_scene(picture: &Picture, what: &str) {
    let mut levels: Vec<i32> = picture.rgb.iter().map(|&p| level(p)).collect();
    levels.sort_unstable();
    let percentile = |q: usize| levels[(levels.len() - 1) * q / 100];
    let spread = percentile(95) - percentile(5);
    println!("    {what}: brightness spread {spread} (5th to 95th percentile)");
    assert!(
        spread > 10 * ROUNDING,
        "{what}: brightness spreads over {spread} levels only: a blank image?"
    );
}

/// The smallest and largest brightness in the 3×3 neighbourhood of each pixel.
fn neighbourhood_range(picture: &Picture) -> Vec<(i32, i32)> {
    let (w, h) = (picture.width as i32, picture.height as i32);
    let at =
        |x: i32, y: i32| level(picture.rgb[(y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) as usize]);
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let around = (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| at(x + dx, y + dy)));
            around.fold((i32::MAX, i32::MIN), |(lo, hi), l| (lo.min(l), hi.max(l)))
        })
        .collect()
}

/// Largest brightness range of a pixel's 3×3 neighbourhood for it to count as off every
/// silhouette: four roundings, below the contrast of most edges in the showcase's scenes
/// (albedos, lit against shaded faces).
const SMOOTH: i32 = 4 * ROUNDING;

/// Checks that `darker` (AO on) differs from `lighter` (AO off) as AO does: it scales the
/// ambient light down and changes nothing else.
///
/// Bevy's SSAO needs MSAA off, while the showcase's other cameras keep Bevy's default
/// 4×, so a silhouette pixel may show one side of the edge in one image and a blend in
/// the other. Only pixels whose
/// neighbourhoods span at most [`SMOOTH`] in both images are compared: an edge through
/// one contrasts by no more than that, so MSAA moves it by at most [`SMOOTH`], the most
/// AO may appear to brighten it. At least `min_darker` must get darker beyond
/// [`ROUNDING`].
fn assert_only_darkens(darker: &Picture, lighter: &Picture, min_darker: usize, what: &str) {
    assert_eq!(
        (darker.width, darker.height),
        (lighter.width, lighter.height),
        "{what}: sizes differ"
    );
    let smooth = |p: &Picture| {
        neighbourhood_range(p)
            .into_iter()
            .map(|(lo, hi)| hi - lo <= SMOOTH)
            .collect::<Vec<_>>()
    };
    let (smooth_darker, smooth_lighter) = (smooth(darker), smooth(lighter));
    let (mut compared, mut count, mut brightest) = (0, 0, i32::MIN);
    for i in 0..darker.rgb.len() {
        if !(smooth_darker[i] && smooth_lighter[i]) {
            continue;
        }
        compared += 1;
        let change = level(darker.rgb[i]) - level(lighter.rgb[i]);
        brightest = brightest.max(change);
        if change < -ROUNDING {
            count += 1;
        }
    }
    println!(
        "    {what}: {count} of {compared} pixels off edges darker, largest brightening \
         {brightest} levels"
    );
    assert!(
        brightest <= SMOOTH,
        "{what}: a pixel off every edge got {brightest} levels brighter"
    );
    assert!(
        count >= min_darker,
        "{what}: only {count} pixels got darker, expected at least {min_darker}"
    );
}

/// Pixels whose brightness differs between `a` and `b` beyond [`ROUNDING`].
fn pixels_differing(a: &Picture, b: &Picture) -> usize {
    a.rgb
        .iter()
        .zip(&b.rgb)
        .filter(|(p, q)| (level(**p) - level(**q)).abs() > ROUNDING)
        .count()
}

/// Path of a built example (`cargo test` builds the examples next to the test binaries).
pub fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let path = exe
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("examples")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.exists(),
        "{} is missing: build the examples first",
        path.display()
    );
    path
}

fn run(name: &str, args: &[&str], out: &PathBuf) -> Vec<u8> {
    let _ = std::fs::remove_file(out);
    let status = Command::new(example(name))
        .args(args)
        .arg("--out")
        .arg(out)
        .status()
        .unwrap_or_else(|e| panic!("{name} did not start: {e}"));
    assert!(status.success(), "{name} {args:?} failed: {status}");
    let bytes = std::fs::read(out).unwrap_or_else(|e| panic!("{name} wrote no image: {e}"));
    assert!(bytes.len() > 100, "{name} wrote an empty image");
    let _ = std::fs::remove_file(out);
    // As for the harness's frames: `SSAO_TEST_DUMP=DIR` keeps the images for looking at.
    if let Some(dir) = std::env::var_os("SSAO_TEST_DUMP") {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(out.file_name().unwrap()), &bytes).unwrap();
    }
    bytes
}

pub fn showcase_headless_differs_from_no_ao(_h: &mut crate::harness::Harness) {
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    // The lit scene's reasoning below (albedos under sun and shade) needs the sun.
    let size = ["--headless", "--size", "160x90", "--lighting", "sun"];
    let with_ao = run(
        "showcase",
        &size,
        &dir.join(format!("mlssao-showcase-{pid}.png")),
    );
    let without = run(
        "showcase",
        &[&size[..], &["--no-ao"]].concat(),
        &dir.join(format!("mlssao-showcase-noao-{pid}.png")),
    );
    let with_ao = Picture::decode(&with_ao, "showcase");
    let without = Picture::decode(&without, "showcase --no-ao");
    assert_eq!((with_ao.width, with_ao.height), (160, 90));
    assert_shows_a_scene(&with_ao, "showcase");
    assert_shows_a_scene(&without, "showcase --no-ao");
    // The floor's creases with the side wall and the back wall together cross the
    // view's 160 columns, each darkening at least one pixel off the crease's own edge.
    assert_only_darkens(&with_ao, &without, 160, "showcase, AO against none");
}

pub fn compare_builtin_headless_writes_both_halves(_h: &mut crate::harness::Harness) {
    let out = std::env::temp_dir().join(format!("mlssao-compare-{}.png", std::process::id()));
    let bytes = run("compare_builtin", &["--headless", "--size", "96x54"], &out);
    let strip = Picture::decode(&bytes, "compare_builtin");
    // The two halves side by side: ours on the left, Bevy's on the right.
    assert_eq!((strip.width, strip.height), (2 * 96, 54));
    let ours = strip.crop(0, 96);
    let bevy = strip.crop(96, 96);
    assert_shows_a_scene(&ours, "compare_builtin, our half");
    assert_shows_a_scene(&bevy, "compare_builtin, Bevy's half");
    // Same camera, scene and lights: the halves differ only in how much each AO takes
    // off the ambient light, so each is closer to the other than to a flat image of its
    // own mean brightness (which the scene's contrast keeps far away).
    let mean_deviation = |p: &Picture| {
        let levels: Vec<f64> = p.rgb.iter().map(|&c| level(c) as f64).collect();
        let mean = levels.iter().sum::<f64>() / levels.len() as f64;
        levels.iter().map(|l| (l - mean).abs()).sum::<f64>() / levels.len() as f64
    };
    let between = ours
        .rgb
        .iter()
        .zip(&bevy.rgb)
        .map(|(&a, &b)| (level(a) - level(b)).abs() as f64)
        .sum::<f64>()
        / ours.rgb.len() as f64;
    let contrast = mean_deviation(&ours).min(mean_deviation(&bevy));
    println!(
        "    compare_builtin: halves differ by {between:.1} levels on average, contrast {contrast:.1}"
    );
    assert!(
        between < 0.5 * contrast,
        "compare_builtin: the halves differ by {between:.1} levels on average, as much as \
         the scene's own contrast ({contrast:.1}): not the same view"
    );
    // Two different AOs (radius 0.5 against Bevy's fixed 0.7285 among others) darken
    // the creases by different amounts: the halves differ along at least one row.
    let differing = pixels_differing(&ours, &bevy);
    println!("    compare_builtin: {differing} pixels differ between the halves");
    assert!(
        differing >= 96,
        "compare_builtin: the halves differ in {differing} pixels only"
    );
}

/// The split view puts AO beside none: the same camera on both halves, so they differ by
/// AO alone, and the ambient lighting preset lets AO take more light off than the sun's.
pub fn showcase_split_view_shows_ao_beside_none(_h: &mut crate::harness::Harness) {
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    let render = |lighting: &str| {
        let args = [
            "--headless",
            "--size",
            "160x90",
            "--split",
            "ao-off",
            "--lighting",
            lighting,
        ];
        let out = dir.join(format!("mlssao-split-{lighting}-{pid}.png"));
        let picture = Picture::decode(&run("showcase", &args, &out), "showcase --split");
        (picture.crop(0, 80), picture.crop(80, 80))
    };
    let mut darkening = Vec::new();
    for lighting in ["ambient", "sun"] {
        let (ours, none) = render(lighting);
        let what = format!("split view under {lighting} light");
        assert_shows_a_scene(&none, &what);
        // Each half is a 80 × 90 view of the showcase room from the same pose. The floor's
        // creases with the side wall and the back wall together cross its 80 columns, each
        // darkening at least one pixel off the crease's own edge.
        assert_only_darkens(&ours, &none, 80, &what);
        let mean =
            |p: &Picture| p.rgb.iter().map(|&c| level(c) as f64).sum::<f64>() / p.rgb.len() as f64;
        darkening.push(mean(&none) - mean(&ours));
        println!(
            "    {what}: AO takes {:.1} levels off on average",
            darkening[darkening.len() - 1]
        );
    }
    // AO scales the ambient light only. The ambient preset has 4000 of it and no sun,
    // the sun preset 1500 and a sun that AO leaves alone, so AO darkens more under the
    // ambient preset wherever the tonemapper keeps some of the difference.
    assert!(
        darkening[0] > darkening[1],
        "AO takes {:.1} levels off under ambient light, {:.1} under the sun: the ambient \
         preset does not show AO better",
        darkening[0],
        darkening[1]
    );
}

/// The split view with Bevy's SSAO shows it: Bevy's half (the left one, where Bevy's SSAO
/// works in a viewport, see the showcase's `Split::Bevy`) is lit, differs from the same
/// half without AO, and only darkens it. Under the ambient preset AO is the only shading
/// that changes; the floor's creases with the side wall and the back wall cross the 80
/// columns, each darkening at least one pixel off the crease's own edge, as in
/// [`showcase_split_view_shows_ao_beside_none`]. Our AO then takes the right half.
pub fn showcase_split_view_shows_bevy_ssao(_h: &mut crate::harness::Harness) {
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    let render = |split: &str| {
        let args = [
            "--headless",
            "--size",
            "160x90",
            "--split",
            split,
            "--lighting",
            "ambient",
        ];
        let out = dir.join(format!("mlssao-split-{split}-{pid}.png"));
        Picture::decode(&run("showcase", &args, &out), "showcase --split")
    };
    let bevy_split = render("bevy");
    let (bevy, ours) = (bevy_split.crop(0, 80), bevy_split.crop(80, 80));
    // `--split ao-off`: ours on the left, none on the right, of the same 80 × 90 view.
    let none = render("ao-off").crop(80, 80);
    assert_shows_a_scene(&bevy, "split view, Bevy's half");
    assert_shows_a_scene(&ours, "split view, our half beside Bevy's");
    let differing = pixels_differing(&bevy, &none);
    println!("    split view: Bevy's half differs from no AO in {differing} pixels");
    assert!(
        differing >= 80,
        "split view: Bevy's half differs from no AO in {differing} pixels only"
    );
    assert_only_darkens(&bevy, &none, 80, "split view, Bevy's SSAO against none");
}

/// A glTF file whose texture is a JPEG, as most published scenes have, loads in the
/// examples, and its texture shows: Bevy's glTF loader rejects `image/jpeg` unless the
/// examples' build enables Bevy's `jpeg` feature.
pub fn showcase_loads_a_jpeg_textured_gltf(_h: &mut crate::harness::Harness) {
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    let gltf = dir.join(format!("mlssao-jpeg-corner-{pid}.gltf"));
    let jpeg = dir.join(format!("mlssao-jpeg-corner-{pid}.jpg"));
    // A flat orange texture: red well above green, green well above blue.
    const ORANGE: [u8; 3] = [230, 120, 30];
    let texture = image::RgbImage::from_pixel(16, 16, image::Rgb(ORANGE));
    texture
        .save_with_format(&jpeg, image::ImageFormat::Jpeg)
        .expect("cannot write the JPEG texture");
    let texture = jpeg.file_name().and_then(|n| n.to_str()).unwrap();
    write_corner_gltf(&gltf, Some((texture, "image/jpeg")));
    let out = dir.join(format!("mlssao-jpeg-{pid}.png"));
    let bytes = run(
        "showcase",
        &[
            "--headless",
            "--size",
            "160x90",
            "--scene",
            gltf.to_str().unwrap(),
        ],
        &out,
    );
    let _ = std::fs::remove_file(&gltf);
    let _ = std::fs::remove_file(&jpeg);
    let picture = Picture::decode(&bytes, "JPEG-textured glTF");
    assert_shows_a_scene(&picture, "JPEG-textured glTF");
    // White light on the orange albedo keeps the channels' order (tonemapping acts on
    // each channel monotonically, and the background is grey): the framed floor and wall
    // cover most of the view, so most pixels are orange. Without the texture the
    // material is white and no pixel is.
    let orange = picture
        .rgb
        .iter()
        .filter(|[r, g, b]| *r as i32 > *g as i32 + 20 && *g as i32 > *b as i32 + 10)
        .count();
    println!(
        "    JPEG-textured glTF: {orange} of {} pixels orange",
        picture.rgb.len()
    );
    assert!(
        orange * 4 >= picture.rgb.len(),
        "the JPEG texture does not show: {orange} of {} pixels are orange",
        picture.rgb.len()
    );
}

/// A scene whose texture is in a format the examples' build leaves out (WebP) fails to
/// load with an error that names Bevy's feature for it.
pub fn missing_image_format_names_its_feature(_h: &mut crate::harness::Harness) {
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    let gltf = dir.join(format!("mlssao-webp-corner-{pid}.gltf"));
    let webp = dir.join(format!("mlssao-webp-corner-{pid}.webp"));
    // Never decoded: without the feature no loader reads it.
    std::fs::write(&webp, b"RIFF\0\0\0\0WEBP").unwrap();
    let texture = webp.file_name().and_then(|n| n.to_str()).unwrap();
    write_corner_gltf(&gltf, Some((texture, "image/webp")));
    let output = Command::new(example("showcase"))
        .args([
            "--headless",
            "--size",
            "32x18",
            "--scene",
            gltf.to_str().unwrap(),
        ])
        .output()
        .expect("the showcase did not start");
    let _ = std::fs::remove_file(&gltf);
    let _ = std::fs::remove_file(&webp);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let message = stderr
        .lines()
        .skip_while(|line| !line.starts_with("cannot load"))
        .collect::<Vec<_>>()
        .join("\n");
    println!("    WebP texture: {message}");
    assert!(
        !output.status.success(),
        "the showcase rendered a scene whose texture it cannot read"
    );
    assert!(
        message.contains("`webp` cargo feature"),
        "the error does not name the `webp` feature:\n{stderr}"
    );
}

/// Writes a glTF file with one mesh: a 2 × 2 floor meeting a 2 × 2 wall, so AO darkens
/// the crease. Positions, normals, texture coordinates and indices sit in a base64
/// buffer inside the JSON; `texture` (a file name beside it, and its MIME type) becomes
/// the base colour.
fn write_corner_gltf(path: &std::path::Path, texture: Option<(&str, &str)>) {
    type Quad = ([f32; 3], [f32; 3], [f32; 3], [f32; 3]);
    let quads: [Quad; 2] = [
        // (corner, edge u, edge v, normal): floor y = 0, wall z = −1.
        (
            [-1.0, 0.0, -1.0],
            [0.0, 0.0, 2.0],
            [2.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ),
        (
            [-1.0, 0.0, -1.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [0.0, 0.0, 1.0],
        ),
    ];
    let (mut positions, mut normals, mut uvs, mut indices) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (i, (corner, u, v, normal)) in quads.iter().enumerate() {
        for (a, b) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            positions.extend((0..3).map(|k| corner[k] + a * u[k] + b * v[k]));
            normals.extend_from_slice(normal);
            uvs.extend([a, b]);
        }
        let base = 4 * i as u16;
        indices.extend([0, 1, 2, 0, 2, 3].map(|k| base + k));
    }
    let mut bytes: Vec<u8> = positions
        .iter()
        .flat_map(|f: &f32| f.to_le_bytes())
        .collect();
    bytes.extend(normals.iter().flat_map(|f: &f32| f.to_le_bytes()));
    bytes.extend(uvs.iter().flat_map(|f: &f32| f.to_le_bytes()));
    bytes.extend(indices.iter().flat_map(|i: &u16| i.to_le_bytes()));
    let (p_len, t_len, i_len) = (positions.len() * 4, uvs.len() * 4, indices.len() * 2);
    let material = match texture {
        Some((uri, mime)) => format!(
            r#","materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0}},"metallicFactor":0}}}}],
"textures":[{{"source":0}}],"images":[{{"uri":"{uri}","mimeType":"{mime}"}}]"#
        ),
        None => String::new(),
    };
    let material_index = if texture.is_some() {
        r#","material":0"#
    } else {
        ""
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1,"TEXCOORD_0":2}},"indices":3{material_index}}}]}}],
"buffers":[{{"byteLength":{total},"uri":"data:application/octet-stream;base64,{data}"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{p_len}}},{{"buffer":0,"byteOffset":{p_len},"byteLength":{p_len}}},{{"buffer":0,"byteOffset":{t_start},"byteLength":{t_len}}},{{"buffer":0,"byteOffset":{i_start},"byteLength":{i_len}}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":8,"type":"VEC3","min":[-1,0,-1],"max":[1,2,1]}},{{"bufferView":1,"componentType":5126,"count":8,"type":"VEC3"}},{{"bufferView":2,"componentType":5126,"count":8,"type":"VEC2"}},{{"bufferView":3,"componentType":5123,"count":12,"type":"SCALAR"}}]{material}}}"#,
        total = bytes.len(),
        data = base64(&bytes),
        t_start = 2 * p_len,
        i_start = 2 * p_len + t_len,
    );
    std::fs::write(path, json).unwrap();
}

fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &b)| n | (b as u32) << (16 - 8 * i));
        for i in 0..4 {
            out.push(if i <= chunk.len() {
                ALPHABET[(n >> (18 - 6 * i) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    out
}

/// `--scene PATH.gltf` loads a user's file; our AO and Bevy's both change its image.
pub fn showcase_loads_a_gltf_scene(_h: &mut crate::harness::Harness) {
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    let gltf = dir.join(format!("mlssao-corner-{pid}.gltf"));
    write_corner_gltf(&gltf, None);
    let gltf_arg = gltf.to_str().unwrap();
    let render = |extra: &[&str], name: &str| {
        let mut args = vec![
            "--headless",
            "--size",
            "160x90",
            "--scene",
            gltf_arg,
            "--lighting",
            "sun",
            "--msaa",
            "off",
        ];
        args.extend_from_slice(extra);
        run(
            "showcase",
            &args,
            &dir.join(format!("mlssao-gltf-{name}-{pid}.png")),
        )
    };
    let ours = render(&[], "ours");
    let ours_ao = render(&["--debug-view", "ao"], "ours-ao");
    let bevy = render(&["--bevy-ssao"], "bevy");
    let without = render(&["--no-ao"], "none");
    let _ = std::fs::remove_file(&gltf);
    let ours = Picture::decode(&ours, "glTF, our AO");
    let ours_ao = Picture::decode(&ours_ao, "glTF, our AO's debug view");
    let bevy = Picture::decode(&bevy, "glTF, Bevy's SSAO");
    let without = Picture::decode(&without, "glTF, no AO");
    assert_shows_a_scene(&without, "glTF, no AO");

    // Our AO sees the file's crease. The debug view shows the AO as grey levels (AO ·
    // 255 per channel). Within a quarter radius of the crease the closed form is 0.72 or
    // less, and the shader's bias and steps brighten it by 0.11 at most (the corner
    // profile test's band), so those pixels stay below 0.9; the crease crosses more than
    // a quarter of the framed view (40 columns). Elsewhere the floor, the wall and the
    // background are unoccluded, so the median is 1 (within rounding).
    let mut grey: Vec<i32> = ours_ao.rgb.iter().map(|&p| level(p)).collect();
    let dark = grey.iter().filter(|&&l| l < (0.9 * 765.0) as i32).count();
    grey.sort_unstable();
    let median = grey[grey.len() / 2];
    println!("    glTF, our AO's debug view: {dark} pixels below 0.9, median {median} of 765");
    assert!(
        dark >= 40,
        "our AO darkens {dark} pixels of the glTF crease only"
    );
    assert!(
        median >= 765 - ROUNDING,
        "our AO's debug view has a median of {median} of 765: unoccluded surfaces are dark"
    );

    // In the lit image the sun drowns the ambient light (the file's white surfaces would
    // clip under the ambient preset): either AO darkens the crease by a few levels only,
    // all on the edge between floor and wall that the first comparison leaves out. Off
    // the edges neither may brighten anything. Every mode here has MSAA off, so the images
    // differ by AO alone, pixel for pixel: each AO must darken the crease, which crosses
    // more than 40 columns of the view, in at least one pixel a column.
    assert_only_darkens(&ours, &without, 0, "glTF, our AO against none");
    assert_only_darkens(&bevy, &without, 0, "glTF, Bevy's SSAO against none");
    for (what, picture) in [("our AO", &ours), ("Bevy's SSAO", &bevy)] {
        let darker = picture
            .rgb
            .iter()
            .zip(&without.rgb)
            .filter(|(a, b)| level(**a) < level(**b))
            .count();
        println!("    glTF: {what} darkens {darker} pixels against no AO");
        assert!(
            darker >= 40,
            "glTF: {what} darkens {darker} pixels only against no AO"
        );
    }
    // Both AOs run with MSAA off, so their images differ by AO alone, pixel for pixel: any
    // difference is real. Our radius is 5 % of the scene's diagonal (0.17), Bevy's a
    // fixed 0.7285, so their bands along the crease differ along its length.
    let differing = ours
        .rgb
        .iter()
        .zip(&bevy.rgb)
        .filter(|(a, b)| a != b)
        .count();
    println!("    glTF: {differing} pixels differ between our AO and Bevy's");
    assert!(
        differing >= 40,
        "our AO and Bevy's differ in {differing} pixels only"
    );
}
