//! Procedural test scenes, shared by the GPU tests and the examples.
//!
//! A scene is a list of meshes with transforms and colours plus a default camera, so the
//! same geometry can be spawned in a Bevy world and, later, traced on the CPU.

#![allow(dead_code)]

use bevy::prelude::*;

/// One mesh instance of a scene.
#[derive(Clone)]
pub struct SceneObject {
    pub mesh: Mesh,
    pub transform: Transform,
    pub color: Color,
    /// Drawn from both sides (thin sheets such as grass blades).
    pub double_sided: bool,
    /// An alpha mask (`AlphaMode::Mask`) from a texture on the mesh's `UV_0`.
    pub mask: Option<AlphaMask>,
}

impl SceneObject {
    pub fn new(mesh: impl Into<Mesh>, transform: Transform, color: Color) -> Self {
        Self {
            mesh: mesh.into(),
            transform,
            color,
            double_sided: false,
            mask: None,
        }
    }
}

/// A grey axis-aligned box of `size` centred at `centre`.
pub fn grey_box(size: Vec3, centre: Vec3) -> SceneObject {
    SceneObject::new(
        Cuboid::from_size(size),
        Transform::from_translation(centre),
        Color::srgb(0.7, 0.7, 0.7),
    )
}

/// A texture whose alpha decides where a surface exists: kept where the (bilinearly
/// filtered) alpha reaches `cutoff`.
#[derive(Clone)]
pub struct AlphaMask {
    /// Texels across and down.
    pub size: UVec2,
    /// One alpha per texel, rows from the top (v = 0).
    pub alpha: Vec<u8>,
    pub cutoff: f32,
}

impl AlphaMask {
    /// An sRGB texture, white, with this alpha, filtered bilinearly and clamped at the
    /// edges; kept in the main world too, where the reference reads it.
    pub fn image(&self) -> Image {
        use bevy::{
            asset::RenderAssetUsages,
            image::ImageSampler,
            render::render_resource::{Extent3d, TextureDimension, TextureFormat},
        };
        let data = self
            .alpha
            .iter()
            .flat_map(|&a| [255, 255, 255, a])
            .collect();
        let mut image = Image::new(
            Extent3d {
                width: self.size.x,
                height: self.size.y,
                depth_or_array_layers: 1,
            },
            TextureDimension::D2,
            data,
            TextureFormat::Rgba8UnormSrgb,
            RenderAssetUsages::default(),
        );
        image.sampler = ImageSampler::linear();
        image
    }

    /// Opaque above `v_hole` (a fraction of the height from the top), transparent below:
    /// with `rows` texel rows, of which `v_hole · rows` must be a whole number so that the
    /// filtered alpha crosses 0.5 exactly at v = v_hole.
    pub fn hole_below(v_hole: f32, rows: u32) -> Self {
        let opaque_rows = (v_hole * rows as f32).round() as u32;
        Self {
            size: UVec2::new(1, rows),
            alpha: (0..rows)
                .map(|row| if row < opaque_rows { 255 } else { 0 })
                .collect(),
            cutoff: 0.5,
        }
    }
}

/// Geometry plus the camera pose it is meant to be seen from.
#[derive(Clone)]
pub struct Scene {
    pub name: &'static str,
    pub objects: Vec<SceneObject>,
    /// Camera pose: eye position and the point it looks at.
    pub eye: Vec3,
    pub target: Vec3,
}

impl Scene {
    pub fn camera_transform(&self) -> Transform {
        Transform::from_translation(self.eye).looking_at(self.target, Vec3::Y)
    }

    /// The same scene and camera pose, `factor` times larger about the origin.
    pub fn scaled(mut self, factor: f32) -> Self {
        for object in &mut self.objects {
            object.transform = Transform::from_scale(Vec3::splat(factor)) * object.transform;
        }
        self.eye *= factor;
        self.target *= factor;
        self
    }

    /// [`spawn`](Self::spawn) straight into `world`, its commands applied.
    pub fn spawn_in_world<M: Component + Clone>(self, world: &mut World, marker: M) {
        world.resource_scope(|world, mut meshes: Mut<Assets<Mesh>>| {
            world.resource_scope(|world, mut materials: Mut<Assets<StandardMaterial>>| {
                let mut commands = world.commands();
                self.spawn(&mut commands, &mut meshes, &mut materials, marker);
            });
        });
        world.flush();
    }

    /// Spawns every object with a `StandardMaterial`, each tagged with `marker`.
    pub fn spawn<M: Component + Clone>(
        self,
        commands: &mut Commands,
        meshes: &mut Assets<Mesh>,
        materials: &mut Assets<StandardMaterial>,
        marker: M,
    ) {
        for object in self.objects {
            let material = materials.add(StandardMaterial {
                base_color: object.color,
                perceptual_roughness: 0.9,
                double_sided: object.double_sided,
                cull_mode: (!object.double_sided)
                    .then_some(bevy::render::render_resource::Face::Back),
                alpha_mode: object
                    .mask
                    .as_ref()
                    .map_or(AlphaMode::Opaque, |mask| AlphaMode::Mask(mask.cutoff)),
                ..default()
            });
            if let Some(mask) = &object.mask {
                // The image joins the material once commands apply, before any frame.
                let image = mask.image();
                let material = material.clone();
                commands.queue(move |world: &mut World| {
                    let image = world.resource_mut::<Assets<Image>>().add(image);
                    if let Some(mut material) = world
                        .resource_mut::<Assets<StandardMaterial>>()
                        .get_mut(&material)
                    {
                        material.base_color_texture = Some(image);
                    }
                });
            }
            commands.spawn((
                Mesh3d(meshes.add(object.mesh)),
                MeshMaterial3d(material),
                object.transform,
                marker.clone(),
            ));
        }
    }
}

const FLOOR: Color = Color::srgb(0.8, 0.8, 0.78);
const WALL: Color = Color::srgb(0.75, 0.72, 0.7);

pub fn floor(half_size: f32) -> SceneObject {
    SceneObject::new(
        Plane3d::new(Vec3::Y, Vec2::splat(half_size)).mesh().build(),
        Transform::IDENTITY,
        FLOOR,
    )
}

/// A back wall in the plane z = 0, facing +z, standing on the floor.
fn back_wall(half_width: f32, height: f32) -> SceneObject {
    SceneObject::new(
        Plane3d::new(Vec3::Z, Vec2::new(half_width, height * 0.5))
            .mesh()
            .build(),
        Transform::from_xyz(0.0, height * 0.5, 0.0),
        WALL,
    )
}

/// A large flat floor seen at 45° from 5 units away.
pub fn plane() -> Scene {
    Scene {
        name: "plane",
        objects: vec![floor(60.0)],
        eye: Vec3::new(0.0, 5.0, 5.0),
        target: Vec3::ZERO,
    }
}

/// A floor meeting a wall at 90°; the crease runs along the x axis at y = z = 0.
pub fn corner() -> Scene {
    Scene {
        name: "corner",
        objects: vec![floor(20.0), back_wall(20.0, 10.0)],
        eye: Vec3::new(0.0, 1.6, 3.2),
        target: Vec3::new(0.0, 0.2, 0.0),
    }
}

/// View depths behind the first panel of [`stacked_panels`]'s panels: one within the
/// default layer separation (0.05) of the first, then four 0.3 apart.
pub const STACKED_PANEL_DEPTHS: [f32; 6] = [0.0, 0.02, 0.3, 0.6, 0.9, 1.2];

/// Six parallel panels facing the eye, each wider than the view, at
/// [`STACKED_PANEL_DEPTHS`] behind the first (3 units from the eye), each a different
/// colour: every texel holds six surfaces, more than the layers most settings have.
pub fn stacked_panels() -> Scene {
    let colours = [WALL, FLOOR, Color::srgb(0.6, 0.3, 0.2)];
    Scene {
        name: "stacked_panels",
        objects: STACKED_PANEL_DEPTHS
            .iter()
            .enumerate()
            .map(|(i, depth)| {
                SceneObject::new(
                    Plane3d::new(Vec3::Z, Vec2::new(10.0, 10.0)).mesh().build(),
                    Transform::from_xyz(0.0, 0.0, -depth),
                    colours[i % colours.len()],
                )
            })
            .collect(),
        eye: Vec3::new(0.0, 0.0, 3.0),
        target: Vec3::ZERO,
    }
}

/// A pole of radius 0.1 and height 2 standing on the floor at the origin.
pub fn pole() -> Scene {
    Scene {
        name: "pole",
        objects: vec![
            floor(20.0),
            SceneObject::new(
                Cylinder::new(0.1, 2.0).mesh().resolution(48).build(),
                Transform::from_xyz(0.0, 1.0, 0.0),
                Color::srgb(0.6, 0.3, 0.2),
            ),
        ],
        eye: Vec3::new(0.0, 1.5, 3.0),
        target: Vec3::new(0.0, 0.3, 0.0),
    }
}

/// The floor and back wall of [`corner`], with a horizontal pole of radius 0.15 whose
/// surface stays 0.7 from the wall and 0.52 above the floor (more than the default
/// radius). From the eye the pole hides the wall from just above the crease to 0.47 up,
/// whose occlusion a single depth layer cannot see, and its silhouette lies far in front
/// of the wall (a halo for single-layer AO).
pub fn pole_before_crease() -> Scene {
    Scene {
        name: "pole_before_crease",
        objects: vec![
            floor(20.0),
            back_wall(20.0, 10.0),
            SceneObject::new(
                Cylinder::new(0.15, 4.0).mesh().resolution(32).build(),
                Transform::from_xyz(0.0, 0.67, 1.0)
                    .with_rotation(Quat::from_rotation_z(core::f32::consts::FRAC_PI_2)),
                Color::srgb(0.6, 0.3, 0.2),
            ),
        ],
        eye: Vec3::new(0.0, 1.6, 3.2),
        target: Vec3::new(0.0, 0.2, 0.0),
    }
}

/// Radius of the pole of [`thin_pole_over_floor`]: 0.05 of the default AO radius (0.5).
pub const THIN_POLE_RADIUS: f32 = 0.025;
/// Gap between the floor and the underside of the pole of [`thin_pole_over_floor`]: 0.4 of
/// the default AO radius.
pub const THIN_POLE_GAP: f32 = 0.2;

/// A pole of radius [`THIN_POLE_RADIUS`] lying along the x axis, [`THIN_POLE_GAP`] above
/// the floor and 20 long (past both sides of the view), seen from above and in front: the
/// floor under it (its foot line is z = 0) shows beside it, about 20 rows below its image at
/// 320×180. Light reaches that floor through the gap, which a horizon search takes for solid.
pub fn thin_pole_over_floor() -> Scene {
    Scene {
        name: "thin_pole_over_floor",
        objects: vec![
            floor(20.0),
            SceneObject::new(
                Cylinder::new(THIN_POLE_RADIUS, 20.0)
                    .mesh()
                    .resolution(24)
                    .build(),
                Transform::from_xyz(0.0, THIN_POLE_GAP + THIN_POLE_RADIUS, 0.0)
                    .with_rotation(Quat::from_rotation_z(core::f32::consts::FRAC_PI_2)),
                Color::srgb(0.6, 0.3, 0.2),
            ),
        ],
        eye: Vec3::new(0.0, 1.2, 1.6),
        target: Vec3::new(0.0, 0.1, 0.0),
    }
}

/// How the occluding panel of [`pole_before_masked_wall`] and
/// [`panel_past_the_left_edge`] is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Panel {
    /// Opaque, whole.
    Solid,
    /// Whole, with an alpha mask that removes its lower part.
    MaskedHole,
    /// Opaque, its lower part cut off in the geometry: what `MaskedHole` must look like.
    Cut,
    /// Whole and opaque, single-sided, its back toward the camera: the prepass culls it.
    BackFacing,
    /// No panel.
    None,
}

/// A vertical panel of `size`, standing on the floor at `base` and facing `normal`; the
/// lower `hole` of its height is missing, masked or cut, as `kind` says.
fn panel(kind: Panel, base: Vec3, size: Vec2, hole: f32, normal: Vec3) -> Option<SceneObject> {
    // The rectangle mesh faces +z, with v = 0 at its top edge.
    let facing = Quat::from_rotation_arc(Vec3::Z, normal);
    let (height, mask) = match kind {
        Panel::None => return None,
        Panel::Solid | Panel::BackFacing => (size.y, None),
        // 50 texel rows: the hole's edge falls on a texel boundary for hole = k / 50.
        Panel::MaskedHole => (size.y, Some(AlphaMask::hole_below(1.0 - hole / size.y, 50))),
        Panel::Cut => (size.y - hole, None),
    };
    let facing = if kind == Panel::BackFacing {
        Quat::from_rotation_y(core::f32::consts::PI) * facing
    } else {
        facing
    };
    let mut object = SceneObject::new(
        Rectangle::new(size.x, height).mesh().build(),
        Transform::from_translation(base + Vec3::Y * (size.y - height * 0.5)).with_rotation(facing),
        WALL,
    );
    object.mask = mask;
    Some(object)
}

/// [`pole_before_crease`] with its back wall made as `kind` says, the lower 0.6 of it
/// missing (masked or cut): the pole hides that part, so only the layers behind the
/// first show whether it is there.
pub fn pole_before_masked_wall(kind: Panel) -> Scene {
    let mut scene = pole_before_crease();
    scene.name = "pole_before_masked_wall";
    scene.objects.remove(1);
    scene
        .objects
        .extend(panel(kind, Vec3::ZERO, Vec2::new(40.0, 10.0), 0.6, Vec3::Z));
    scene
}

/// [`plane`] with a 2 × 2 panel just past the left edge of the view, facing the centre,
/// made as `kind` says (its lower half missing where masked or cut): it occludes the
/// floor at the edge but shows in no pixel, so only the border shows it.
pub fn panel_past_the_left_edge(kind: Panel) -> Scene {
    let mut scene = plane();
    scene.name = "panel_past_the_left_edge";
    scene.objects.extend(panel(
        kind,
        Vec3::new(-5.75, 0.0, 0.0),
        Vec2::new(2.0, 2.0),
        1.0,
        Vec3::X,
    ));
    scene
}

/// Crossed pairs of alpha-masked quads (foliage cards, as games draw plants) over a
/// floor, with a stone among them: the masks' holes must not occlude.
pub fn foliage() -> Scene {
    // A card's texture: five tapering blades on a transparent ground, 32 × 32 texels.
    let size = 32u32;
    let alpha = (0..size * size)
        .map(|i| {
            let (x, y) = ((i % size) as f32 + 0.5, (i / size) as f32 + 0.5);
            let height = 1.0 - y / size as f32;
            let blade = ((x / size as f32) * 5.0).fract() - 0.5;
            // Blades narrow from 0.8 of their pitch at the ground to nothing at the top.
            if blade.abs() < 0.4 * (1.0 - height) {
                255
            } else {
                0
            }
        })
        .collect();
    let mask = AlphaMask {
        size: UVec2::splat(size),
        alpha,
        cutoff: 0.5,
    };
    let mut objects = vec![floor(20.0)];
    for i in 0..24u32 {
        // A deterministic scatter (Weyl sequence) on a 3 m × 2 m patch.
        let u = (0.5 + i as f32 * 0.754_877_7).fract();
        let v = (0.5 + i as f32 * 0.569_840_3).fract();
        let base = Vec3::new(u * 3.0 - 1.5, 0.0, v * 2.0 - 1.2);
        let yaw = i as f32 * 2.399_963;
        let card_size = Vec2::new(0.5, 0.45 + 0.2 * (i as f32 * 0.618_034).fract());
        for turn in [0.0, core::f32::consts::FRAC_PI_2] {
            let mut card = SceneObject::new(
                Rectangle::new(card_size.x, card_size.y).mesh().build(),
                Transform::from_translation(base + Vec3::Y * card_size.y * 0.5)
                    .with_rotation(Quat::from_rotation_y(yaw + turn)),
                Color::srgb(0.3, 0.5, 0.2),
            );
            card.double_sided = true;
            card.mask = Some(mask.clone());
            objects.push(card);
        }
    }
    objects.push(SceneObject::new(
        Sphere::new(0.2).mesh().uv(32, 16),
        Transform::from_xyz(0.2, 0.1, -0.1).with_scale(Vec3::new(1.3, 0.7, 1.0)),
        Color::srgb(0.5, 0.5, 0.5),
    ));
    Scene {
        name: "foliage",
        objects,
        eye: Vec3::new(0.0, 1.4, 2.8),
        target: Vec3::new(0.0, 0.1, -0.2),
    }
}

/// [`plane`] with a box just past the left edge of the view: it occludes the floor at
/// the edge but shows in no pixel.
pub fn box_past_the_left_edge() -> Scene {
    let mut scene = plane();
    scene.name = "box_past_the_left_edge";
    scene.objects.push(block(
        Vec3::new(1.0, 2.0, 1.0),
        Vec3::new(-6.2, 1.0, 0.0),
        WALL,
    ));
    scene
}

/// A room corner with a table, boxes against the walls and a sphere on the floor: contact
/// creases and objects near walls, for the showcase and the benchmark.
pub fn showcase() -> Scene {
    let mut objects = vec![floor(20.0), back_wall(20.0, 6.0)];
    // A side wall in the plane x = −3, facing +x.
    objects.push(SceneObject::new(
        Plane3d::new(Vec3::X, Vec2::new(3.0, 20.0)).mesh().build(),
        Transform::from_xyz(-3.0, 3.0, 0.0),
        WALL,
    ));
    let wood = Color::srgb(0.55, 0.38, 0.25);
    // Table: a top on four legs.
    objects.push(SceneObject::new(
        Cuboid::new(1.6, 0.08, 0.9).mesh().build(),
        Transform::from_xyz(0.4, 0.76, 1.2),
        wood,
    ));
    for (x, z) in [(-0.3, 0.85), (1.1, 0.85), (-0.3, 1.55), (1.1, 1.55)] {
        objects.push(SceneObject::new(
            Cuboid::new(0.07, 0.72, 0.07).mesh().build(),
            Transform::from_xyz(x, 0.36, z),
            wood,
        ));
    }
    // Boxes pushed against the back wall and into the corner.
    for (size, pos, color) in [
        (
            Vec3::new(0.6, 0.6, 0.6),
            Vec3::new(-2.65, 0.3, 0.35),
            Color::srgb(0.3, 0.45, 0.7),
        ),
        (
            Vec3::new(0.4, 0.9, 0.4),
            Vec3::new(-1.9, 0.45, 0.25),
            Color::srgb(0.7, 0.65, 0.4),
        ),
        (
            Vec3::new(0.3, 0.3, 0.3),
            Vec3::new(0.4, 0.95, 1.1),
            Color::srgb(0.75, 0.3, 0.3),
        ),
    ] {
        objects.push(block(size, pos, color));
    }
    objects.push(SceneObject::new(
        Sphere::new(0.35).mesh().uv(48, 24),
        Transform::from_xyz(1.8, 0.35, 0.9),
        Color::srgb(0.8, 0.8, 0.85),
    ));
    Scene {
        name: "showcase",
        objects,
        eye: Vec3::new(2.2, 1.7, 4.2),
        target: Vec3::new(-0.4, 0.5, 0.6),
    }
}

fn block(size: Vec3, center: Vec3, color: Color) -> SceneObject {
    SceneObject::new(
        Cuboid::from_size(size).mesh().build(),
        Transform::from_translation(center),
        color,
    )
}

fn column(radius: f32, height: f32, base: Vec3, color: Color) -> SceneObject {
    SceneObject::new(
        Cylinder::new(radius, height).mesh().resolution(24).build(),
        Transform::from_translation(base + Vec3::Y * height * 0.5),
        color,
    )
}

/// A half-cylinder vault along z, open side down, seen from inside: `radius` wide each
/// side of x = 0, springing at height `spring`.
fn barrel_vault(radius: f32, spring: f32, half_length: f32, segments: u32) -> Mesh {
    use bevy::{
        asset::RenderAssetUsages, mesh::Indices, render::render_resource::PrimitiveTopology,
    };
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for i in 0..=segments {
        let a = core::f32::consts::PI * i as f32 / segments as f32;
        let (s, c) = a.sin_cos();
        for z in [-half_length, half_length] {
            positions.push([radius * c, spring + radius * s, z]);
            // Facing the inside of the vault.
            normals.push([-c, -s, 0.0]);
        }
    }
    let mut indices = Vec::new();
    for i in 0..segments {
        let (a, b, c, d) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
        // Counter-clockwise seen from inside, so the inner side is the front face.
        indices.extend([a, b, c, b, d, c]);
    }
    Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, normals)
    .with_inserted_indices(Indices::U32(indices))
}

const STONE: Color = Color::srgb(0.72, 0.69, 0.64);
const DARK_WOOD: Color = Color::srgb(0.4, 0.27, 0.17);

/// A cathedral-like nave: two rows of columns under arches, a barrel vault, side walls and
/// rows of pews. Many depth layers along every view ray.
pub fn nave() -> Scene {
    let mut objects = vec![floor(30.0)];
    for side in [-1.0f32, 1.0] {
        // Side walls.
        objects.push(block(
            Vec3::new(0.3, 8.0, 40.0),
            Vec3::new(side * 6.5, 4.0, 0.0),
            STONE,
        ));
        for k in -4..=4 {
            let z = k as f32 * 4.0;
            objects.push(column(0.35, 5.0, Vec3::new(side * 3.0, 0.0, z), STONE));
            // A base block at each column's foot.
            objects.push(block(
                Vec3::new(0.9, 0.3, 0.9),
                Vec3::new(side * 3.0, 0.15, z),
                STONE,
            ));
            // The arch to the next column: stones on a half circle.
            if k < 4 {
                for j in 1..8 {
                    let a = core::f32::consts::PI * j as f32 / 8.0;
                    let center =
                        Vec3::new(side * 3.0, 5.0 + 2.0 * a.sin(), z + 2.0 - 2.0 * a.cos());
                    objects.push(SceneObject::new(
                        Cuboid::new(0.5, 0.45, 0.6).mesh().build(),
                        Transform::from_translation(center).with_rotation(Quat::from_rotation_x(
                            -a + core::f32::consts::FRAC_PI_2,
                        )),
                        STONE,
                    ));
                }
            }
        }
    }
    objects.push(SceneObject::new(
        barrel_vault(3.0, 7.0, 18.0, 24),
        Transform::IDENTITY,
        STONE,
    ));
    // Pews: a seat and a backrest per row, in the central aisle's two halves.
    for row in 0..8 {
        let z = -2.0 + row as f32 * 1.6;
        for x in [-1.4f32, 1.4] {
            objects.push(block(
                Vec3::new(2.0, 0.08, 0.45),
                Vec3::new(x, 0.45, z),
                DARK_WOOD,
            ));
            objects.push(block(
                Vec3::new(2.0, 0.5, 0.06),
                Vec3::new(x, 0.75, z + 0.22),
                DARK_WOOD,
            ));
            for leg in [-0.95f32, 0.95] {
                objects.push(block(
                    Vec3::new(0.06, 0.45, 0.45),
                    Vec3::new(x + leg, 0.225, z),
                    DARK_WOOD,
                ));
            }
        }
    }
    Scene {
        name: "nave",
        objects,
        eye: Vec3::new(1.2, 1.7, 13.5),
        target: Vec3::new(-0.5, 2.5, -6.0),
    }
}

/// A field of grass blades 1 cm wide (about 1.5 pixels at 640×360 from the default view),
/// with a stone in it.
pub fn grass() -> Scene {
    use bevy::{
        asset::RenderAssetUsages, mesh::Indices, render::render_resource::PrimitiveTopology,
    };
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    // A deterministic scatter (Weyl sequence) of blades on a 4 m × 4 m patch.
    let count = 6000u32;
    for i in 0..count {
        let u = (0.5 + i as f32 * 0.754_877_7).fract();
        let v = (0.5 + i as f32 * 0.569_840_3).fract();
        let base = Vec3::new(u * 4.0 - 2.0, 0.0, v * 4.0 - 2.0);
        let yaw = (i as f32 * 2.399_963).rem_euclid(core::f32::consts::TAU);
        let height = 0.15 + 0.2 * (i as f32 * 0.618_034).fract();
        let lean = Vec3::new(yaw.cos(), 0.0, yaw.sin()) * 0.05;
        let across = Vec3::new(-yaw.sin(), 0.0, yaw.cos()) * 0.005;
        let normal = across.cross(Vec3::Y + lean).normalize();
        let first = positions.len() as u32;
        for p in [base - across, base + across, base + Vec3::Y * height + lean] {
            positions.push(p.to_array());
            normals.push(normal.to_array());
        }
        indices.extend([first, first + 1, first + 2]);
    }
    let blades = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, normals)
    .with_inserted_indices(Indices::U32(indices));
    let mut blades = SceneObject::new(blades, Transform::IDENTITY, Color::srgb(0.35, 0.55, 0.2));
    blades.double_sided = true;
    Scene {
        name: "grass",
        objects: vec![
            floor(20.0),
            blades,
            SceneObject::new(
                Sphere::new(0.25).mesh().uv(32, 16),
                Transform::from_xyz(0.3, 0.1, 0.2).with_scale(Vec3::new(1.4, 0.8, 1.0)),
                Color::srgb(0.5, 0.5, 0.5),
            ),
        ],
        eye: Vec3::new(0.0, 1.6, 3.2),
        target: Vec3::new(0.0, 0.0, 0.0),
    }
}

/// A table against a wall with a vase, a bowl, stacked books, a torus and a ball: contact
/// creases at many scales.
pub fn still_life() -> Scene {
    let mut objects = vec![floor(20.0), back_wall(20.0, 6.0)];
    objects.push(block(
        Vec3::new(2.4, 0.08, 1.0),
        Vec3::new(0.0, 0.8, 0.6),
        DARK_WOOD,
    ));
    for (x, z) in [(-1.1, 0.2), (1.1, 0.2), (-1.1, 1.0), (1.1, 1.0)] {
        objects.push(block(
            Vec3::new(0.08, 0.76, 0.08),
            Vec3::new(x, 0.38, z),
            DARK_WOOD,
        ));
    }
    let top = 0.84;
    objects.push(column(
        0.12,
        0.45,
        Vec3::new(-0.7, top, 0.4),
        Color::srgb(0.3, 0.4, 0.65),
    ));
    objects.push(SceneObject::new(
        Sphere::new(0.2).mesh().uv(32, 16),
        Transform::from_xyz(-0.15, top + 0.1, 0.7).with_scale(Vec3::new(1.0, 0.5, 1.0)),
        Color::srgb(0.85, 0.82, 0.75),
    ));
    for (i, (w, color)) in [
        (0.36, Color::srgb(0.6, 0.15, 0.15)),
        (0.32, Color::srgb(0.2, 0.35, 0.25)),
        (0.3, Color::srgb(0.75, 0.65, 0.35)),
    ]
    .into_iter()
    .enumerate()
    {
        objects.push(block(
            Vec3::new(w, 0.06, 0.24),
            Vec3::new(0.45, top + 0.03 + i as f32 * 0.06, 0.35),
            color,
        ));
    }
    objects.push(SceneObject::new(
        Torus::new(0.05, 0.14).mesh().build(),
        Transform::from_xyz(0.55, top + 0.05, 0.8),
        Color::srgb(0.7, 0.7, 0.72),
    ));
    objects.push(SceneObject::new(
        Sphere::new(0.18).mesh().uv(32, 16),
        Transform::from_xyz(1.5, 0.18, 1.3),
        Color::srgb(0.8, 0.55, 0.3),
    ));
    Scene {
        name: "still_life",
        objects,
        eye: Vec3::new(0.6, 1.6, 3.0),
        target: Vec3::new(0.0, 0.7, 0.5),
    }
}

/// A corridor with pillars just outside the left and right screen edges, boxes against the
/// walls and a pillar standing in front of the far wall: occluders the first depth layer
/// and the screen do not show.
pub fn corridor() -> Scene {
    let mut objects = vec![floor(20.0)];
    for side in [-1.0f32, 1.0] {
        objects.push(block(
            Vec3::new(0.2, 3.0, 30.0),
            Vec3::new(side * 2.1, 1.5, 0.0),
            WALL,
        ));
        for k in 0..6 {
            let z = 2.0 - k as f32 * 2.5;
            // Pilasters along the walls, partly outside the view.
            objects.push(block(
                Vec3::new(0.35, 3.0, 0.35),
                Vec3::new(side * 1.85, 1.5, z),
                STONE,
            ));
        }
        objects.push(block(
            Vec3::new(0.5, 0.6, 0.7),
            Vec3::new(side * 1.7, 0.3, -3.0 + side),
            DARK_WOOD,
        ));
    }
    // The ceiling, and the far wall with a pillar 0.9 m in front of it.
    objects.push(block(
        Vec3::new(4.4, 0.2, 30.0),
        Vec3::new(0.0, 3.1, 0.0),
        WALL,
    ));
    objects.push(block(
        Vec3::new(4.4, 3.0, 0.2),
        Vec3::new(0.0, 1.5, -10.0),
        WALL,
    ));
    objects.push(column(0.25, 3.0, Vec3::new(0.4, 0.0, -9.0), STONE));
    objects.push(block(
        Vec3::new(0.4, 0.4, 0.4),
        Vec3::new(-0.5, 0.2, -9.7),
        DARK_WOOD,
    ));
    Scene {
        name: "corridor",
        objects,
        eye: Vec3::new(0.0, 1.5, 4.5),
        target: Vec3::new(0.0, 1.2, -4.0),
    }
}

/// The dense scenes of the scaling table: a name, and about how many triangles each has.
pub const DENSE_SCENES: [(&str, u32); 3] = [
    ("dense_10k", 10_000),
    ("dense_100k", 100_000),
    ("dense_1m", 1_000_000),
];

/// Height of the dense scenes' relief at `(x, z)`, and its gradient: two octaves of
/// sines, so every scale of crease appears and the normals are exact.
fn relief(x: f32, z: f32) -> (f32, f32, f32) {
    let h =
        0.25 * (3.0 * x).sin() * (2.5 * z).cos() + 0.12 * (7.0 * x + 1.0).sin() * (6.0 * z).sin();
    let dx =
        0.75 * (3.0 * x).cos() * (2.5 * z).cos() + 0.84 * (7.0 * x + 1.0).cos() * (6.0 * z).sin();
    let dz =
        -0.625 * (3.0 * x).sin() * (2.5 * z).sin() + 0.72 * (7.0 * x + 1.0).sin() * (6.0 * z).cos();
    (h, dx, dz)
}

/// A 4 × 4 sheet subdivided into about `triangles` triangles and displaced by [`relief`],
/// 0.4 above a floor before a back wall and a side wall: the triangle count grows without
/// changing what is on screen, so the capture's cost can be measured per triangle. The
/// sheet's folds hide the floor under it, which the deeper layers see.
pub fn dense_relief(name: &'static str, triangles: u32) -> Scene {
    // Two triangles per grid cell; the floor and walls add 6.
    let cells = ((triangles as f32 / 2.0).sqrt().ceil() as u32).max(1);
    let vertices = cells + 1;
    let (mut positions, mut normals, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..vertices {
        for i in 0..vertices {
            let x = -2.0 + 4.0 * i as f32 / cells as f32;
            let z = -2.0 + 4.0 * j as f32 / cells as f32;
            let (h, dx, dz) = relief(x, z);
            positions.push([x, 0.4 + h, z]);
            normals.push(Vec3::new(-dx, 1.0, -dz).normalize().to_array());
        }
    }
    for j in 0..cells {
        for i in 0..cells {
            let a = j * vertices + i;
            let (b, c, d) = (a + 1, a + vertices, a + vertices + 1);
            // Counter-clockwise seen from above (+y).
            indices.extend([a, c, b, b, c, d]);
        }
    }
    let mesh = Mesh::new(
        bevy::render::render_resource::PrimitiveTopology::TriangleList,
        bevy::asset::RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, normals)
    .with_inserted_indices(bevy::mesh::Indices::U32(indices));
    let mut sheet = SceneObject::new(
        mesh,
        Transform::from_xyz(0.0, 0.0, 2.5),
        Color::srgb(0.7, 0.55, 0.4),
    );
    // Seen from above and, through its folds, from below.
    sheet.double_sided = true;
    Scene {
        name,
        objects: vec![
            floor(6.0),
            back_wall(6.0, 3.0),
            SceneObject::new(
                Plane3d::new(Vec3::X, Vec2::new(1.5, 3.0)).mesh().build(),
                Transform::from_xyz(-3.0, 1.5, 3.0),
                WALL,
            ),
            sheet,
        ],
        eye: Vec3::new(1.5, 3.2, 7.5),
        target: Vec3::new(0.0, 0.3, 2.5),
    }
}

/// The built-in scenes of the trade-off report.
pub fn report_scenes() -> Vec<Scene> {
    vec![
        corner(),
        nave(),
        grass(),
        still_life(),
        corridor(),
        foliage(),
    ]
}

/// A scene by name.
pub fn by_name(name: &str) -> Option<Scene> {
    [
        plane,
        corner,
        pole,
        pole_before_crease,
        box_past_the_left_edge,
        showcase,
        nave,
        grass,
        still_life,
        corridor,
        foliage,
    ]
    .into_iter()
    .map(|f| f())
    .find(|s| s.name == name)
}
