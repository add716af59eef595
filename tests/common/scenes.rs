//! Procedural test scenes, shared by the GPU tests and the examples.
//!
//! A scene is a list of meshes with transforms and colours plus a default camera, so the
//! same geometry can be spawned in a Bevy world and, later, traced on the CPU.

#![allow(dead_code)]

use bevy::prelude::*;

/// One mesh instance of a scene.
pub struct SceneObject {
    pub mesh: Mesh,
    pub transform: Transform,
    pub color: Color,
}

/// Geometry plus the camera pose it is meant to be seen from.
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

    /// Spawns every object with a `StandardMaterial`, each tagged with `marker`.
    pub fn spawn<M: Component + Clone>(
        self,
        commands: &mut Commands,
        meshes: &mut Assets<Mesh>,
        materials: &mut Assets<StandardMaterial>,
        marker: M,
    ) {
        for object in self.objects {
            commands.spawn((
                Mesh3d(meshes.add(object.mesh)),
                MeshMaterial3d(materials.add(StandardMaterial {
                    base_color: object.color,
                    perceptual_roughness: 0.9,
                    ..default()
                })),
                object.transform,
                marker.clone(),
            ));
        }
    }
}

const FLOOR: Color = Color::srgb(0.8, 0.8, 0.78);
const WALL: Color = Color::srgb(0.75, 0.72, 0.7);

fn floor(half_size: f32) -> SceneObject {
    SceneObject {
        mesh: Plane3d::new(Vec3::Y, Vec2::splat(half_size)).mesh().build(),
        transform: Transform::IDENTITY,
        color: FLOOR,
    }
}

/// A back wall in the plane z = 0, facing +z, standing on the floor.
fn back_wall(half_width: f32, height: f32) -> SceneObject {
    SceneObject {
        mesh: Plane3d::new(Vec3::Z, Vec2::new(half_width, height * 0.5))
            .mesh()
            .build(),
        transform: Transform::from_xyz(0.0, height * 0.5, 0.0),
        color: WALL,
    }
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

/// A pole of radius 0.1 and height 2 standing on the floor at the origin.
pub fn pole() -> Scene {
    Scene {
        name: "pole",
        objects: vec![
            floor(20.0),
            SceneObject {
                mesh: Cylinder::new(0.1, 2.0).mesh().resolution(48).build(),
                transform: Transform::from_xyz(0.0, 1.0, 0.0),
                color: Color::srgb(0.6, 0.3, 0.2),
            },
        ],
        eye: Vec3::new(0.0, 1.5, 3.0),
        target: Vec3::new(0.0, 0.3, 0.0),
    }
}

/// A room corner with a table, boxes against the walls and a sphere on the floor: contact
/// creases and objects near walls, for the showcase and the benchmark.
pub fn showcase() -> Scene {
    let mut objects = vec![floor(20.0), back_wall(20.0, 6.0)];
    // A side wall in the plane x = −3, facing +x.
    objects.push(SceneObject {
        mesh: Plane3d::new(Vec3::X, Vec2::new(3.0, 20.0)).mesh().build(),
        transform: Transform::from_xyz(-3.0, 3.0, 0.0),
        color: WALL,
    });
    let wood = Color::srgb(0.55, 0.38, 0.25);
    // Table: a top on four legs.
    objects.push(SceneObject {
        mesh: Cuboid::new(1.6, 0.08, 0.9).mesh().build(),
        transform: Transform::from_xyz(0.4, 0.76, 1.2),
        color: wood,
    });
    for (x, z) in [(-0.3, 0.85), (1.1, 0.85), (-0.3, 1.55), (1.1, 1.55)] {
        objects.push(SceneObject {
            mesh: Cuboid::new(0.07, 0.72, 0.07).mesh().build(),
            transform: Transform::from_xyz(x, 0.36, z),
            color: wood,
        });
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
        objects.push(SceneObject {
            mesh: Cuboid::from_size(size).mesh().build(),
            transform: Transform::from_translation(pos),
            color,
        });
    }
    objects.push(SceneObject {
        mesh: Sphere::new(0.35).mesh().uv(48, 24),
        transform: Transform::from_xyz(1.8, 0.35, 0.9),
        color: Color::srgb(0.8, 0.8, 0.85),
    });
    Scene {
        name: "showcase",
        objects,
        eye: Vec3::new(2.2, 1.7, 4.2),
        target: Vec3::new(-0.4, 0.5, 0.6),
    }
}
