//! Extraction of [`MultiLayerSsao`] into the render world, and the hand-off to Bevy's PBR.
//!
//! Bevy's PBR shader samples ambient occlusion from the texture of its built-in SSAO
//! (mesh view binding 17) when the render-world view carries
//! [`ScreenSpaceAmbientOcclusion`]. For each camera with our component we insert that marker
//! on the render entity only (never in the main world), so Bevy specializes the mesh
//! pipelines for AO and allocates the texture; our last stage writes into it, and
//! [`suppress_builtin_ssao_compute`] keeps Bevy's own AO compute from running.
//!
//! A camera gets ambient occlusion while its render entity carries [`AoView`]. When it
//! stops, this module takes back [`AoView`] and the hand-off; every stage then removes its
//! own per-camera components in [`ViewCleanupSystems`] (with [`remove_without_ao_view`]),
//! so this module knows nothing of the stages.

use bevy::{
    camera::Camera3d,
    core_pipeline::prepass::{
        DepthPrepass, MotionVectorPrepass, NormalPrepass, ViewPrepassTextures,
    },
    pbr::{
        ScreenSpaceAmbientOcclusion, ScreenSpaceAmbientOcclusionResources, SsaoBindGroups,
        SsaoPipelineId, prepare_mesh_view_bind_groups,
    },
    platform::collections::{HashMap, HashSet},
    prelude::*,
    render::{
        Extract, ExtractSchedule, Render, RenderSystems,
        occlusion_culling::OcclusionCulling,
        sync_world::{MainEntity, RenderEntity},
    },
};

use crate::{
    AoDebugView, MultiLayerSsao, MultiLayerSsaoError, ResetAoHistory,
    layer_count::LayerCoverage,
    view_contracts::{AoView, ViewCleanupSystems},
};

pub(crate) fn finish(render_app: &mut SubApp) {
    render_app
        .configure_sets(
            Render,
            ViewCleanupSystems
                .after(RenderSystems::ExtractCommands)
                .before(RenderSystems::PrepareAssets),
        )
        .add_systems(ExtractSchedule, extract_ao_cameras)
        .add_systems(
            Render,
            (
                set_builtin_ssao_aside.in_set(RenderSystems::PrepareResourcesFlush),
                put_builtin_ssao_back
                    .in_set(RenderSystems::Prepare)
                    .after(RenderSystems::PrepareBindGroups),
                suppress_builtin_ssao_compute
                    .after(RenderSystems::Prepare)
                    .before(RenderSystems::Render),
            ),
        );
}

/// Bevy's SSAO texture of a multisampled camera, held while Bevy prepares bind groups.
#[derive(Component)]
struct SetAsideBuiltinSsao(ScreenSpaceAmbientOcclusionResources);

/// Takes Bevy's SSAO texture off our multisampled cameras while `PrepareBindGroups` runs.
///
/// Bevy's SSAO prepares its own bind groups for every view with its texture, binding the
/// prepass's depth and normals as single-sample textures; under MSAA they are
/// multisampled and wgpu rejects the bind group. Its compute never runs on our cameras
/// ([`suppress_builtin_ssao_compute`]), so those bind groups are not needed, but its
/// system is private to `bevy_pbr` and cannot be ordered against. Without the texture
/// in that set, Bevy's SSAO skips the camera, and Bevy's mesh view bind group binds its
/// fallback in place of the AO: [`put_builtin_ssao_back`] returns the texture and
/// prepares the mesh view bind groups again, so PBR samples the AO we write. Our stages
/// prepare their bind groups after that
/// ([`StageBindGroupSystems`](crate::view_contracts::StageBindGroupSystems)).
pub(crate) fn set_builtin_ssao_aside(world: &mut World) {
    let mut views = world.query_filtered::<(Entity, &ViewPrepassTextures), (
        With<AoView>,
        With<ScreenSpaceAmbientOcclusionResources>,
    )>();
    let multisampled: Vec<Entity> = views
        .iter(world)
        .filter(|(_, prepass)| {
            prepass
                .depth
                .as_ref()
                .is_some_and(|depth| depth.texture.texture.sample_count() > 1)
        })
        .map(|(entity, _)| entity)
        .collect();
    for entity in multisampled {
        let mut entity = world.entity_mut(entity);
        if let Some(resources) = entity.take::<ScreenSpaceAmbientOcclusionResources>() {
            entity.insert(SetAsideBuiltinSsao(resources));
        }
    }
}

/// Returns what [`set_builtin_ssao_aside`] took, after `PrepareBindGroups`, and prepares
/// the mesh view bind groups again so that they bind it. Bevy's system runs here as a
/// one-shot system: a second instance in the schedule would make the ordering others
/// declare against it ambiguous.
pub(crate) fn put_builtin_ssao_back(world: &mut World) {
    let mut views = world.query_filtered::<Entity, With<SetAsideBuiltinSsao>>();
    let entities: Vec<Entity> = views.iter(world).collect();
    if entities.is_empty() {
        return;
    }
    for entity in entities {
        let mut entity = world.entity_mut(entity);
        if let Some(SetAsideBuiltinSsao(resources)) = entity.take::<SetAsideBuiltinSsao>() {
            entity.insert(resources);
        }
    }
    if let Err(error) = world.run_system_cached(prepare_mesh_view_bind_groups) {
        bevy::log::error_once!(
            "MultiLayerSsao could not prepare the mesh view bind groups of multisampled cameras ({error}): they render without ambient occlusion."
        );
    }
}

/// What has been reported per camera, so each problem is logged once and not every frame.
#[derive(Default)]
pub(crate) struct Reported {
    /// The fields out of range on each camera, as last warned about.
    invalid_fields: HashMap<MainEntity, HashSet<&'static str>>,
    unusable: HashSet<MainEntity>,
    too_small: HashSet<MainEntity>,
    both_ssao: HashSet<MainEntity>,
    occlusion_culled_layers: HashSet<MainEntity>,
    /// Cameras asking for more layers than their estimator reads.
    unread_layers: HashSet<MainEntity>,
}

/// Bevy's SSAO depth texture, which the hand-off makes Bevy allocate, has 5 mip levels: a
/// viewport needs at least this many pixels on its longer side.
pub(crate) const MIN_VIEWPORT_EDGE: u32 = 16;

/// Why a camera with [`MultiLayerSsao`] cannot get ambient occlusion at all, if it cannot.
fn unusable_reason(depth: bool, normal: bool) -> Option<&'static str> {
    (!depth || !normal).then_some("it requires `DepthPrepass` and `NormalPrepass`")
}

/// Whether a camera with [`MultiLayerSsao`] gets ambient occlusion this frame: usable,
/// active, and with a viewport large enough ([`MIN_VIEWPORT_EDGE`]). The main-world
/// systems that prepare its depth layers ask this too, so they serve no other camera.
pub(crate) fn gets_ambient_occlusion(camera: &Camera, depth: bool, normal: bool) -> bool {
    unusable_reason(depth, normal).is_none()
        && camera.is_active
        && camera
            .physical_viewport_size()
            .is_some_and(|size| size.max_element() >= MIN_VIEWPORT_EDGE)
}

/// What [`gets_ambient_occlusion`] asks of a camera besides the camera itself.
pub(crate) type UsableCamera = (Has<DepthPrepass>, Has<NormalPrepass>);

type CameraQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        RenderEntity,
        &'static Camera,
        &'static MultiLayerSsao,
        Option<&'static AoDebugView>,
        Has<DepthPrepass>,
        Has<NormalPrepass>,
        Has<ScreenSpaceAmbientOcclusion>,
        Has<OcclusionCulling>,
        Has<MotionVectorPrepass>,
        Has<ResetAoHistory>,
    ),
    With<Camera3d>,
>;

pub(crate) fn extract_ao_cameras(
    mut commands: Commands,
    cameras: Extract<CameraQuery>,
    builtin_cameras: Extract<Query<(), With<ScreenSpaceAmbientOcclusion>>>,
    extracted: Query<(Entity, &MainEntity), With<AoView>>,
    coverage: Res<LayerCoverage>,
    mut reported: Local<Reported>,
) {
    let mut live = HashSet::new();
    for (
        main,
        render,
        camera,
        settings,
        debug_view,
        depth,
        normal,
        builtin,
        occlusion_culling,
        motion_vectors,
        reset_history,
    ) in &cameras
    {
        let main = MainEntity::from(main);
        if let Some(problem) = unusable_reason(depth, normal) {
            if reported.unusable.insert(main) {
                error!(
                    "MultiLayerSsao on camera {main:?} is disabled: {problem}. The camera renders without ambient occlusion."
                );
            }
            continue;
        }
        reported.unusable.remove(&main);
        if !camera.is_active {
            continue;
        }
        if let Some(size) = camera.physical_viewport_size()
            && size.max_element() < MIN_VIEWPORT_EDGE
        {
            if reported.too_small.insert(main) {
                warn!(
                    "MultiLayerSsao on camera {main:?} is skipped while its viewport is {}×{} pixels: Bevy's SSAO textures, which carry the AO, need {MIN_VIEWPORT_EDGE} pixels on the longer side. The camera renders without ambient occlusion.",
                    size.x, size.y
                );
            }
            continue;
        }
        reported.too_small.remove(&main);
        if builtin && reported.both_ssao.insert(main) {
            warn!(
                "Camera {main:?} has both MultiLayerSsao and Bevy's ScreenSpaceAmbientOcclusion; MultiLayerSsao is used and the built-in SSAO compute is skipped."
            );
        }

        if occlusion_culling && settings.layers.count > 1 {
            if reported.occlusion_culled_layers.insert(main) {
                warn!(
                    "Camera {main:?} has OcclusionCulling and MultiLayerSsao with {} layers: occlusion culling removes the hidden meshes the layers behind the first exist for. Remove OcclusionCulling from the camera.",
                    settings.layers.count
                );
            }
        } else {
            reported.occlusion_culled_layers.remove(&main);
        }
        let read = settings.estimator.layers_read();
        if settings.layers.count > read {
            if reported.unread_layers.insert(main) {
                warn!(
                    "Camera {main:?} asks MultiLayerSsao for {} depth layers; its {} estimator reads {read}, and only what it reads is captured. VisibilityBitmask and RayMarched read every layer.",
                    settings.layers.count,
                    settings.estimator.name()
                );
            }
        } else {
            reported.unread_layers.remove(&main);
        }
        // The component's fields, then the debug view's layer: one table, one warning per
        // camera and field.
        let mut fields = Vec::new();
        settings.clamp_reporting(|field| fields.push(field));
        let debug_view = debug_view
            .copied()
            .unwrap_or_default()
            .clamp_reporting(settings, |field| fields.push(field));
        if fields.is_empty() {
            reported.invalid_fields.remove(&main);
        } else {
            let known = reported.invalid_fields.entry(main).or_default();
            if let Some(new) = newly_out_of_range(known, MultiLayerSsaoError { fields }) {
                warn!("{new}; clamped into range for camera {main:?}.");
            }
        }

        live.insert(render);
        let (settings, sampled_layers) = coverage.settings_for(main, settings);
        // The plugin adds the motion vectors when accumulation is switched on; until they
        // are there (the first frame), the camera renders without accumulation.
        let accumulates = settings.accumulates(debug_view) && motion_vectors;
        commands.entity(render).insert((
            AoView {
                settings,
                debug_view,
                sampled_layers,
                accumulates,
                reset_history,
            },
            ScreenSpaceAmbientOcclusion::default(),
        ));
    }

    // Cameras whose component was removed, or that stopped qualifying: take back the
    // hand-off so Bevy's PBR stops sampling a texture nobody writes. Without their
    // `AoView`, the stages remove their own components (`ViewCleanupSystems`).
    for (render, main) in &extracted {
        if live.contains(&render) {
            continue;
        }
        // A camera that also has Bevy's own SSAO keeps Bevy's components.
        let still_has_builtin = builtin_cameras.contains(main.id());
        let mut entity = commands.entity(render);
        entity.remove::<AoView>();
        if !still_has_builtin {
            entity.remove::<(
                ScreenSpaceAmbientOcclusion,
                ScreenSpaceAmbientOcclusionResources,
                SsaoPipelineId,
                SsaoBindGroups,
            )>();
        }
    }
    reported
        .invalid_fields
        .retain(|main, _| cameras.contains(main.id()));
    reported
        .both_ssao
        .retain(|main| cameras.contains(main.id()));
    reported.unusable.retain(|main| cameras.contains(main.id()));
    reported
        .occlusion_culled_layers
        .retain(|main| cameras.contains(main.id()));
    reported
        .unread_layers
        .retain(|main| cameras.contains(main.id()));
    reported
        .too_small
        .retain(|main| cameras.contains(main.id()));
}

/// The fields of `error` that were not out of range when `known` was last updated, if
/// any: one warning per camera and field, repeated only after the field was back in
/// range. `known` becomes the fields out of range now.
fn newly_out_of_range(
    known: &mut HashSet<&'static str>,
    error: MultiLayerSsaoError,
) -> Option<MultiLayerSsaoError> {
    let now: HashSet<&'static str> = error.fields.iter().map(|field| field.name).collect();
    let fields: Vec<_> = error
        .fields
        .into_iter()
        .filter(|field| !known.contains(field.name))
        .collect();
    *known = now;
    (!fields.is_empty()).then_some(MultiLayerSsaoError { fields })
}

/// Removes the pipeline id Bevy's SSAO prepares for our cameras, so its `Core3d` system
/// finds no view to run on. Runs after `Prepare`, where Bevy (re)inserts the id.
fn suppress_builtin_ssao_compute(world: &mut World) {
    let mut views = world.query_filtered::<Entity, (With<AoView>, With<SsaoPipelineId>)>();
    let entities: Vec<Entity> = views.iter(world).collect();
    for entity in entities {
        world.entity_mut(entity).remove::<SsaoPipelineId>();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera's warnings name each field once while it stays out of range, whatever
    /// else changes, and again after it was back in range.
    #[test]
    fn one_warning_per_camera_and_field() {
        let mut known = HashSet::default();
        let bad = |radius: f32, steps: u32| {
            MultiLayerSsao {
                radius,
                steps,
                ..default()
            }
            .validate()
            .unwrap_err()
        };
        let names = |error: Option<MultiLayerSsaoError>| -> Vec<&'static str> {
            error.map_or(Vec::new(), |e| e.fields.iter().map(|f| f.name).collect())
        };
        assert_eq!(
            names(newly_out_of_range(&mut known, bad(-1.0, 8))),
            ["radius"]
        );
        // Another bad radius, the same field: no new warning.
        assert!(names(newly_out_of_range(&mut known, bad(-2.0, 8))).is_empty());
        // A second field: only it is named.
        assert_eq!(
            names(newly_out_of_range(&mut known, bad(-2.0, 0))),
            ["steps"]
        );
        // The radius back in range, then out again: named again.
        assert!(names(newly_out_of_range(&mut known, bad(0.5, 0))).is_empty());
        assert_eq!(
            names(newly_out_of_range(&mut known, bad(-1.0, 0))),
            ["radius"]
        );
    }
}
