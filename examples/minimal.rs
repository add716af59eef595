//! The fewest lines that add the plugin to a game: `cargo run --example minimal`.

use bevy::prelude::*;
use bevy_multilayer_ssao::{MultiLayerSsao, MultiLayerSsaoPlugin};

fn main() {
    App::new()
        .add_plugins((DefaultPlugins, MultiLayerSsaoPlugin))
        .add_systems(Startup, setup)
        .run();
}

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    // The component brings the depth and normal prepasses it needs; the camera keeps
    // Bevy's default 4× MSAA.
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(2.0, 2.0, 3.0).looking_at(Vec3::new(0.0, 0.5, 0.0), Vec3::Y),
        MultiLayerSsao::default(),
    ));
    let material = materials.add(Color::srgb(0.8, 0.8, 0.8));
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(10.0, 10.0))),
        MeshMaterial3d(material.clone()),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Cuboid::new(1.0, 1.0, 1.0))),
        MeshMaterial3d(material),
        Transform::from_xyz(0.0, 0.5, 0.0),
    ));
}
