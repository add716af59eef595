//! The command line: the flags `tradeoff` accepts (see the crate's documentation), parsed
//! into [`Args`], and the usage message every bad flag, scene or configuration ends with.

use std::path::PathBuf;

use bevy::math::{UVec2, Vec3};

use crate::support;

pub(crate) struct Args {
    pub(crate) scene: Option<String>,
    pub(crate) camera: Option<(Vec3, Vec3)>,
    pub(crate) fov_degrees: f32,
    pub(crate) radius: Option<f32>,
    pub(crate) size: UVec2,
    pub(crate) spp: u32,
    pub(crate) configs: String,
    pub(crate) out: PathBuf,
}

fn parse_vec3(text: &str) -> Option<Vec3> {
    let v: Vec<f32> = text
        .split(',')
        .map(|c| c.trim().parse().ok())
        .collect::<Option<_>>()?;
    (v.len() == 3).then(|| Vec3::new(v[0], v[1], v[2]))
}

pub(crate) fn usage(message: &str) -> ! {
    eprintln!("tradeoff: {message}");
    eprintln!(
        "usage: tradeoff [--scene NAME|PATH.gltf|PATH.glb] [--camera EX,EY,EZ:TX,TY,TZ] [--fov DEG] [--radius R] [--size WxH] [--spp N] [--configs LIST] [--out DIR]"
    );
    std::process::exit(2);
}

pub(crate) fn parse_args() -> Args {
    let value = support::arg_value;
    let number = |flag: &str| {
        value(flag).map(|v| {
            v.parse::<f32>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .unwrap_or_else(|| usage(&format!("{flag} needs a positive number, got `{v}`")))
        })
    };
    Args {
        scene: value("--scene"),
        camera: value("--camera").map(|c| {
            c.split_once(':')
                .and_then(|(e, t)| Some((parse_vec3(e)?, parse_vec3(t)?)))
                .unwrap_or_else(|| usage("--camera needs EX,EY,EZ:TX,TY,TZ"))
        }),
        fov_degrees: number("--fov").unwrap_or(45.0),
        radius: number("--radius"),
        size: value("--size")
            .map(|s| support::parse_size(&s).unwrap_or_else(|| usage("--size needs WxH")))
            .unwrap_or(UVec2::new(640, 360)),
        spp: number("--spp").map_or(256, |n| n as u32).max(1),
        configs: value("--configs").unwrap_or_else(|| "all".into()),
        out: value("--out").map_or_else(|| PathBuf::from("target/tradeoff"), PathBuf::from),
    }
}
