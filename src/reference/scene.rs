//! The geometry the reference traces: world-space triangles, with the alpha masks of
//! `StandardMaterial`s, read from the main world.

use std::{
    collections::HashMap,
    hash::{Hash, Hasher},
    sync::Arc,
};

use bevy::{
    image::{
        ImageAddressMode, ImageFilterMode, ImageSampler, ImageSamplerBorderColor,
        ImageSamplerDescriptor,
    },
    mesh::{Indices, PrimitiveTopology, UvChannel, VertexAttributeValues},
    prelude::*,
    render::render_resource::TextureFormat,
};

/// The alpha below which Bevy's prepass discards an `AlphaMode::AlphaToCoverage` fragment
/// without MSAA (`PREMULTIPLIED_ALPHA_CUTOFF` in `pbr_prepass_functions.wgsl`). The
/// reference models a camera without MSAA; under MSAA the prepass writes coverage instead.
const ALPHA_TO_COVERAGE_CUTOFF: f32 = 0.05;

/// What the reference traces: world-space triangles, some of them alpha-masked.
///
/// Built from a Bevy world by [`scene_geometry`], or from plain triangles (all opaque) with
/// [`SceneGeometry::opaque`]; traced by [`Tracer::from_geometry`](super::Tracer::from_geometry).
#[derive(Clone, Debug, Default)]
pub struct SceneGeometry {
    pub(super) triangles: Vec<[Vec3; 3]>,
    /// Parallel to `triangles`, or empty when no triangle is masked.
    pub(super) masked: Vec<Option<MaskedTriangle>>,
    pub(super) masks: Vec<AlphaMask>,
}

/// A triangle whose material discards fragments below an alpha cutoff.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct MaskedTriangle {
    /// Index into [`SceneGeometry::masks`].
    pub mask: u32,
    /// Texture coordinates of the corners, with the material's `uv_transform` applied
    /// (an affine map, so it commutes with the barycentric interpolation).
    pub uv: [Vec2; 3],
}

/// One material's alpha test: `base_alpha × texture alpha ≥ cutoff` keeps a hit.
#[derive(Clone, Debug)]
pub(super) struct AlphaMask {
    pub cutoff: f32,
    pub base_alpha: f32,
    pub texture: Arc<AlphaTexture>,
}

impl AlphaMask {
    /// Whether a hit at texture coordinate `uv` is discarded, as Bevy's
    /// `prepass_alpha_discard` does (`alpha < cutoff` discards).
    pub fn discards(&self, uv: Vec2) -> bool {
        self.base_alpha * self.texture.sample(uv) < self.cutoff
    }
}

/// The alpha channel of a base-colour texture at mip level 0, with its sampler.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct AlphaTexture {
    pub size: UVec2,
    /// Alpha per texel, row-major from v = 0.
    pub alpha: Vec<f32>,
    pub address_mode: [ImageAddressMode; 2],
    /// The alpha outside the image under `ImageAddressMode::ClampToBorder`.
    pub border_alpha: f32,
    /// `true` for nearest filtering, `false` for bilinear.
    pub nearest: bool,
}

impl AlphaTexture {
    /// The filtered alpha at `uv`, as a GPU sampler at level 0 computes it.
    pub fn sample(&self, uv: Vec2) -> f32 {
        let p = uv * self.size.as_vec2();
        if self.nearest {
            return self.texel(p.x.floor() as i64, p.y.floor() as i64);
        }
        // Texel centres sit at half-integers.
        let p = p - 0.5;
        let base = p.floor();
        let f = p - base;
        let (x, y) = (base.x as i64, base.y as i64);
        // `a + (b − a) f` returns equal texels exactly, so alpha at the cutoff stays at it.
        let lerp = |a: f32, b: f32, f: f32| a + (b - a) * f;
        let row = |y: i64| lerp(self.texel(x, y), self.texel(x + 1, y), f.x);
        lerp(row(y), row(y + 1), f.y)
    }

    fn texel(&self, x: i64, y: i64) -> f32 {
        let wrap = |i: i64, n: u32, mode: ImageAddressMode| {
            let n = i64::from(n);
            match mode {
                ImageAddressMode::ClampToEdge => Some(i.clamp(0, n - 1)),
                ImageAddressMode::Repeat => Some(i.rem_euclid(n)),
                ImageAddressMode::MirrorRepeat => {
                    let m = i.rem_euclid(2 * n);
                    Some(if m < n { m } else { 2 * n - 1 - m })
                }
                ImageAddressMode::ClampToBorder => (0..n).contains(&i).then_some(i),
            }
        };
        match (
            wrap(x, self.size.x, self.address_mode[0]),
            wrap(y, self.size.y, self.address_mode[1]),
        ) {
            (Some(x), Some(y)) => self.alpha[y as usize * self.size.x as usize + x as usize],
            _ => self.border_alpha,
        }
    }
}

impl SceneGeometry {
    /// Plain triangles in world space, all opaque.
    pub fn opaque(triangles: Vec<[Vec3; 3]>) -> Self {
        Self {
            triangles,
            ..default()
        }
    }

    /// The world-space triangles, masked ones included.
    pub fn triangles(&self) -> &[[Vec3; 3]] {
        &self.triangles
    }

    /// How many of the triangles are alpha-masked by a texture.
    pub fn masked_count(&self) -> usize {
        self.masked.iter().flatten().count()
    }

    /// Feeds everything that changes a trace into `state` (for the reference cache).
    pub(super) fn hash_into(&self, state: &mut impl Hasher) {
        fn floats(state: &mut impl Hasher, values: impl IntoIterator<Item = f32>) {
            values.into_iter().for_each(|f| f.to_bits().hash(state));
        }
        floats(
            state,
            self.triangles.iter().flatten().flat_map(|v| v.to_array()),
        );
        for masked in &self.masked {
            match masked {
                Some(m) => {
                    m.mask.hash(state);
                    floats(state, m.uv.iter().flat_map(|uv| uv.to_array()));
                }
                None => u32::MAX.hash(state),
            }
        }
        for mask in &self.masks {
            let texture = &*mask.texture;
            floats(state, [mask.cutoff, mask.base_alpha, texture.border_alpha]);
            texture.size.to_array().hash(state);
            texture.address_mode.map(|m| m as u8).hash(state);
            texture.nearest.hash(state);
            floats(state, texture.alpha.iter().copied());
        }
    }
}

impl From<Vec<[Vec3; 3]>> for SceneGeometry {
    fn from(triangles: Vec<[Vec3; 3]>) -> Self {
        Self::opaque(triangles)
    }
}

/// The geometry of every mesh entity in `world`, as Bevy's depth prepass draws it.
///
/// Reads `Mesh3d` + `GlobalTransform` with the `Assets<Mesh>` (meshes must keep their
/// main-world copy, which is Bevy's default), and `MeshMaterial3d<StandardMaterial>` with
/// `Assets<StandardMaterial>` and `Assets<Image>` where present. What counts:
///
/// - Skipped: hidden entities (`InheritedVisibility` false), meshes that are not triangle
///   lists or strips, and materials that the prepass does not draw (`AlphaMode::Blend`,
///   `Premultiplied`, `Add`, `Multiply`).
/// - Alpha-masked: `AlphaMode::Mask(cutoff)`, and `AlphaMode::AlphaToCoverage` with the
///   prepass's cutoff without MSAA, 0.05. A hit is kept where
///   `base_color.alpha() × texture alpha ≥ cutoff`, the texture alpha being the
///   `base_color_texture` sampled at the hit's UV (`base_color_channel`, then
///   `uv_transform`), as `prepass_alpha_discard` does. The texture is read at level 0 from
///   the main-world `Image`, with its sampler's address modes and `mag_filter`
///   (`ImageSampler::Default` is taken as `ImagePlugin::default()`'s linear sampler);
///   mipmaps are not modelled, so a minified texture's alpha may differ from the render's.
///   Without that UV channel, or without a texture, the base alpha alone decides for the
///   whole mesh. The 8-bit RGBA and BGRA formats, `Rgb10a2Unorm`, `Rgba16Unorm`,
///   `Rgba32Float` and formats without alpha (alpha 1) are read; a texture that is not
///   loaded, has no main-world data or has another format (compressed ones, for example)
///   counts as alpha 1, with a warning.
/// - Everything else is opaque, including other material types.
///
/// The tracer is two-sided, while Bevy culls the back faces of single-sided materials: an
/// open single-sided surface seen from behind is invisible in the render but occludes in
/// the reference. Keep such surfaces facing the camera, or make them double-sided.
pub fn scene_geometry(world: &mut World) -> SceneGeometry {
    let mut query = world.query::<(
        &Mesh3d,
        &GlobalTransform,
        Option<&InheritedVisibility>,
        Option<&MeshMaterial3d<StandardMaterial>>,
    )>();
    let meshes = world.resource::<Assets<Mesh>>();
    let materials = world.get_resource::<Assets<StandardMaterial>>();
    let images = world.get_resource::<Assets<Image>>();
    let mut geometry = SceneGeometry::default();
    let mut masks = HashMap::new();
    let mut textures = HashMap::new();
    for (mesh, transform, visibility, material) in query.iter(world) {
        if visibility.is_some_and(|v| !v.get()) {
            continue;
        }
        let material = material.and_then(|m| Some((m.id(), materials?.get(&m.0)?)));
        let cutoff = match material.map(|(_, m)| m.alpha_mode) {
            None | Some(AlphaMode::Opaque) => None,
            Some(AlphaMode::Mask(cutoff)) => Some(cutoff),
            Some(AlphaMode::AlphaToCoverage) => Some(ALPHA_TO_COVERAGE_CUTOFF),
            Some(
                AlphaMode::Blend | AlphaMode::Premultiplied | AlphaMode::Add | AlphaMode::Multiply,
            ) => continue,
        };
        let Some(mesh) = meshes.get(&mesh.0) else {
            continue;
        };
        let Some(VertexAttributeValues::Float32x3(positions)) =
            mesh.attribute(Mesh::ATTRIBUTE_POSITION)
        else {
            continue;
        };

        // A masked material with a usable texture and UVs masks per hit; otherwise its
        // alpha is one constant, which keeps or drops the whole mesh.
        let mut mask = None;
        if let (Some(cutoff), Some((id, material))) = (cutoff, material) {
            let base_alpha = material.base_color.alpha();
            let uv_attribute = match material.base_color_channel {
                UvChannel::Uv0 => Mesh::ATTRIBUTE_UV_0,
                UvChannel::Uv1 => Mesh::ATTRIBUTE_UV_1,
            };
            let texture = material.base_color_texture.as_ref().and_then(|handle| {
                textures
                    .entry(handle.id())
                    .or_insert_with(|| alpha_texture(handle, images))
                    .clone()
            });
            match (texture, mesh.attribute(uv_attribute)) {
                (Some(texture), Some(VertexAttributeValues::Float32x2(uvs))) => {
                    let index = *masks.entry(id).or_insert_with(|| {
                        geometry.masks.push(AlphaMask {
                            cutoff,
                            base_alpha,
                            texture,
                        });
                        geometry.masks.len() as u32 - 1
                    });
                    mask = Some((index, uvs, material.uv_transform));
                }
                _ if base_alpha < cutoff => continue,
                _ => {}
            }
        }

        let affine = transform.affine();
        let positions: Vec<Vec3> = positions
            .iter()
            .map(|p| affine.transform_point3(Vec3::from(*p)))
            .collect();
        let indices: Vec<usize> = match mesh.indices() {
            Some(Indices::U16(i)) => i.iter().map(|&i| i as usize).collect(),
            Some(Indices::U32(i)) => i.iter().map(|&i| i as usize).collect(),
            None => (0..positions.len()).collect(),
        };
        let corners: Vec<[usize; 3]> = match mesh.primitive_topology() {
            PrimitiveTopology::TriangleList => indices
                .chunks_exact(3)
                .map(|t| [t[0], t[1], t[2]])
                .collect(),
            PrimitiveTopology::TriangleStrip => {
                indices.windows(3).map(|t| [t[0], t[1], t[2]]).collect()
            }
            _ => continue,
        };
        for [a, b, c] in corners {
            let (Some(&pa), Some(&pb), Some(&pc)) =
                (positions.get(a), positions.get(b), positions.get(c))
            else {
                continue;
            };
            let masked = match &mask {
                Some((index, uvs, uv_transform)) => {
                    let uv =
                        |i: usize| Some(uv_transform.transform_point2(Vec2::from(*uvs.get(i)?)));
                    let (Some(ua), Some(ub), Some(uc)) = (uv(a), uv(b), uv(c)) else {
                        continue;
                    };
                    Some(MaskedTriangle {
                        mask: *index,
                        uv: [ua, ub, uc],
                    })
                }
                None => None,
            };
            geometry.triangles.push([pa, pb, pc]);
            geometry.masked.push(masked);
        }
    }
    if geometry.masked.iter().all(Option::is_none) {
        geometry.masked = Vec::new();
    }
    geometry
}

/// The alpha of a base-colour texture, or `None` where it is 1 everywhere (or unknown,
/// with a warning).
fn alpha_texture(
    handle: &Handle<Image>,
    images: Option<&Assets<Image>>,
) -> Option<Arc<AlphaTexture>> {
    let name = || {
        handle
            .path()
            .map_or_else(|| format!("{:?}", handle.id()), ToString::to_string)
    };
    let Some(image) = images.and_then(|images| images.get(handle)) else {
        warn!(
            "reference: base colour texture {} is not loaded; its alpha counts as 1",
            name()
        );
        return None;
    };
    let format = image.texture_descriptor.format;
    let decode: fn(&[u8]) -> f32 = match format {
        // sRGB encodes colour only; alpha is linear in every format.
        TextureFormat::Rgba8Unorm
        | TextureFormat::Rgba8UnormSrgb
        | TextureFormat::Bgra8Unorm
        | TextureFormat::Bgra8UnormSrgb => |t| f32::from(t[3]) / 255.0,
        TextureFormat::Rgba8Snorm => |t| (f32::from(t[3] as i8) / 127.0).max(-1.0),
        TextureFormat::Rgb10a2Unorm => |t| f32::from(t[3] >> 6) / 3.0,
        TextureFormat::Rgba16Unorm => |t| f32::from(u16::from_le_bytes([t[6], t[7]])) / 65535.0,
        TextureFormat::Rgba32Float => |t| f32::from_le_bytes([t[12], t[13], t[14], t[15]]),
        // No alpha channel: the sampler returns 1.
        TextureFormat::R8Unorm
        | TextureFormat::R8Snorm
        | TextureFormat::Rg8Unorm
        | TextureFormat::Rg8Snorm
        | TextureFormat::R16Unorm
        | TextureFormat::Rg16Unorm
        | TextureFormat::R16Float
        | TextureFormat::Rg16Float
        | TextureFormat::R32Float
        | TextureFormat::Rg32Float
        | TextureFormat::Rg11b10Ufloat
        | TextureFormat::Rgb9e5Ufloat => return None,
        _ => {
            warn!(
                "reference: base colour texture {} has format {format:?}, which the reference \
                 cannot read; its alpha counts as 1",
                name()
            );
            return None;
        }
    };
    let size = UVec2::new(
        image.texture_descriptor.size.width,
        image.texture_descriptor.size.height,
    );
    let texel_bytes = format.block_copy_size(None).unwrap_or(0) as usize;
    let texels = size.x as usize * size.y as usize;
    // Level 0 of layer 0 comes first in either of Bevy's data orders.
    let Some(data) = image
        .data
        .as_deref()
        .filter(|d| texels > 0 && d.len() >= texels * texel_bytes)
    else {
        warn!(
            "reference: base colour texture {} has no main-world data; its alpha counts as 1",
            name()
        );
        return None;
    };
    let descriptor = match &image.sampler {
        ImageSampler::Default => ImageSamplerDescriptor::linear(),
        ImageSampler::Descriptor(d) => d.clone(),
    };
    let border_alpha = match descriptor.border_color {
        Some(ImageSamplerBorderColor::OpaqueBlack | ImageSamplerBorderColor::OpaqueWhite) => 1.0,
        _ => 0.0,
    };
    Some(Arc::new(AlphaTexture {
        size,
        alpha: data[..texels * texel_bytes]
            .chunks_exact(texel_bytes)
            .map(decode)
            .collect(),
        address_mode: [descriptor.address_mode_u, descriptor.address_mode_v],
        border_alpha,
        nearest: descriptor.mag_filter == ImageFilterMode::Nearest,
    }))
}
