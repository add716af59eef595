//! The GPU test suite: one binary, one headless Bevy app, cases run in order on the main
//! thread (Bevy's renderer wants a single owner). The shader cases need no GPU.
//!
//! `cargo test --test gpu` runs everything; `cargo test --test gpu -- corner` runs the
//! cases whose name contains `corner`.

#[path = "../common/scenes.rs"]
mod scenes;
#[path = "../common/support/mod.rs"]
mod support;

mod ao;
mod budget;
mod compatibility;
mod dependencies;
mod estimators;
mod examples;
mod harness;
mod layers;
mod lighting;
mod reference;
mod registry;
mod resolution;
mod shaders;
mod stress;
mod temporal;
mod texel_reads;

use std::{
    panic::{AssertUnwindSafe, catch_unwind},
    time::Instant,
};

use harness::Harness;

/// A case that needs no GPU.
type CpuCase = fn();
/// A case that renders through the shared app.
type GpuCase = fn(&mut Harness);

/// `(name, function)` pairs named after the function's path.
macro_rules! cases {
    ($($module:ident :: $case:ident),* $(,)?) => {
        &[$((concat!(stringify!($module), "::", stringify!($case)), $module::$case)),*]
    };
}

const CPU_CASES: &[(&str, CpuCase)] = cases![
    shaders::every_permutation_composes_and_validates,
    registry::every_case_is_registered,
    dependencies::a_game_compiles_bevy_and_nothing_else_of_ours,
];

// Order matters in one way: `builtin_ssao_skipped_and_spans_recorded` checks that Bevy's
// SSAO has never run in this app, so cases that run it come after.
const GPU_CASES: &[(&str, GpuCase)] = cases![
    ao::flat_plane_is_unoccluded,
    ao::corner_perspective,
    ao::corner_orthographic,
    ao::pole_darkens_floor_at_its_foot,
    ao::presets_give_finite_ao_in_unit_range,
    ao::intensity_and_power_follow_their_formula,
    ao::builtin_ssao_skipped_and_spans_recorded,
    ao::capture_stops_when_the_camera_loses_its_ao,
    ao::missing_prepass_logs_one_error,
    ao::out_of_range_fields_warn_once_each,
    ao::blur_smooths_and_can_be_switched_off,
    ao::blur_sharpness_stops_at_depth_edges,
    ao::footprint_clamp_bounds_the_sample_reach,
    ao::footprint_clamp_holds_for_a_kernel_just_wider_than_it,
    resolution::dual_at_its_thresholds_matches_full_and_half,
    resolution::refinement_is_empty_on_a_plane_and_grows_on_grass,
    resolution::wider_refinement_window_refines_a_superset,
    resolution::odd_sizes_keep_their_edges,
    resolution::dual_refines_every_pixel_at_4k,
    ao::switching_to_builtin_ssao_on_the_same_camera,
    lighting::direct_light_is_untouched,
    lighting::ambient_changes_only_where_occluded,
    lighting::debug_view_shows_ao,
    lighting::removing_the_component_restores_the_plain_image,
    stress::scene_scale_does_not_change_ao,
    stress::radius_extremes,
    stress::near_plane_extremes,
    stress::geometry_at_the_depth_extremes,
    stress::camera_inside_a_mesh,
    stress::field_of_view_extremes,
    stress::orthographic_extremes,
    stress::tiny_odd_and_thin_targets,
    stress::settings_at_their_limits,
    stress::out_of_range_settings_are_clamped,
    stress::hdr_does_not_change_ao,
    stress::split_screen_matches_single_cameras,
    stress::several_cameras_at_once,
    stress::component_churn_for_a_hundred_frames,
    stress::layers_and_border_toggled_for_a_hundred_frames,
    stress::despawned_camera_releases_its_textures,
    stress::target_resized_every_frame,
    stress::gpu_memory_matches_allocations,
    stress::gpu_memory_with_automatic_layers,
    stress::missing_prepass_renders_without_ao,
    reference::presets_close_to_reference_on_corner,
    reference::horizon_matches_the_corner_closed_form,
    reference::presets_close_to_reference_on_still_life,
    reference::dual_keeps_full_accuracy_on_grass,
    reference::more_samples_converge_toward_the_reference,
    reference::tradeoff_tool_writes_the_csv,
    reference::flight_helmet_against_the_reference,
    compatibility::msaa_ao_matches_msaa_off,
    compatibility::every_msaa_sample_count_darkens_where_the_ao_says,
    compatibility::deferred_camera_gets_the_forward_ao,
    compatibility::taa_converges_the_per_frame_noise,
    compatibility::webgpu_default_limits_disable_the_plugin_with_one_error,
    compatibility::webgpu_limits_with_5_storage_textures_run_every_preset,
    compatibility::webgl2_limits_disable_the_plugin_with_one_error,
    layers::three_layers_halve_the_hidden_occluder_error,
    layers::layers_never_make_the_ao_worse,
    layers::three_layers_reduce_the_halo,
    layers::border_sees_an_occluder_past_the_edge,
    layers::border_keeps_the_edges_as_accurate_as_the_interior,
    layers::extra_layers_change_nothing_without_depth_complexity,
    layers::layer_debug_views_show_the_layers,
    layers::skinned_and_morphed_meshes_are_peeled,
    layers::single_pass_layers_equal_peeled_layers,
    layers::single_pass_keeps_the_nearest_surfaces,
    layers::skipping_unreachable_surfaces_drops_the_far_panels,
    layers::skipping_unreachable_surfaces_keeps_the_ao,
    layers::skipping_unreachable_surfaces_reaches_as_far_as_the_rays,
    layers::auto_layers_follow_the_depth_complexity,
    layers::auto_layers_settle_after_the_scene_changes,
    layers::auto_layers_never_count_partly_drawn_layers,
    temporal::temporal_jitter_moves_the_noise,
    temporal::accumulation_converges_on_a_still_camera,
    estimators::accumulated_creases_converge_to_the_closed_form,
    temporal::spread_cycle_equals_one_frame_of_the_whole_set,
    temporal::camera_cut_starts_from_the_frame,
    temporal::moving_object_leaves_no_trail,
    temporal::moving_object_leaves_no_trail_under_taa,
    temporal::disoccluded_pixels_are_filtered_on_their_first_frame,
    texel_reads::texel_reads_match_each_stage,
    temporal::orthographic_history_follows_the_pixel_footprint,
    temporal::history_follows_a_panning_camera,
    temporal::movers_keep_history_only_within_their_plane,
    temporal::blur_and_display_settings_keep_the_history,
    temporal::settings_changes_and_resizes_restart_the_history,
    temporal::frames_the_ao_stage_skipped_never_enter_the_history,
    temporal::accumulation_toggled_and_resized_for_a_hundred_frames,
    layers::masked_holes_occlude_nothing_in_deeper_layers,
    layers::masked_holes_occlude_nothing_in_the_border,
    layers::border_culls_the_faces_the_prepass_culls,
    layers::first_frames_after_enabling_layers_are_never_stale,
    estimators::cosine_horizon_matches_the_corner_closed_form,
    estimators::bitmask_matches_the_corner_closed_form,
    estimators::ray_marched_matches_the_corner_closed_form,
    estimators::layer_aware_estimators_let_light_under_a_thin_pole,
    estimators::thickness_lets_light_pass_behind_thin_surfaces,
    estimators::falloff_only_brightens_the_cosine_horizon,
    estimators::layer_aware_estimators_recover_hidden_occluders,
    examples::showcase_headless_differs_from_no_ao,
    examples::showcase_loads_a_gltf_scene,
    examples::showcase_loads_a_jpeg_textured_gltf,
    examples::missing_image_format_names_its_feature,
    examples::showcase_split_view_shows_ao_beside_none,
    examples::showcase_split_view_shows_bevy_ssao,
    examples::compare_builtin_headless_writes_both_halves,
    budget::settles_on_the_most_accurate_rung_that_fits,
    budget::follows_the_load_down_and_back_up,
    budget::two_cameras_keep_their_own_budgets,
    budget::without_timestamps_one_warning_and_the_settings_stay,
];

fn main() {
    let filters: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let selected = |name: &str| filters.is_empty() || filters.iter().any(|f| name.contains(f));

    let mut failures = Vec::new();
    let mut passed = 0;
    let mut run = |name: &str, case: &mut dyn FnMut()| {
        let start = Instant::now();
        match catch_unwind(AssertUnwindSafe(case)) {
            Ok(()) => {
                passed += 1;
                println!(
                    "test {name} ... ok ({:.1} s)",
                    start.elapsed().as_secs_f32()
                );
            }
            Err(_) => {
                println!("test {name} ... FAILED");
                failures.push(name.to_string());
            }
        }
    };

    for (name, case) in CPU_CASES.iter().filter(|(n, _)| selected(n)) {
        run(name, &mut || case());
    }
    let gpu_cases: Vec<_> = GPU_CASES.iter().filter(|(n, _)| selected(n)).collect();
    if !gpu_cases.is_empty() {
        let mut harness = Harness::new();
        println!("GPU adapter: {}", harness.adapter_name());
        for (name, case) in gpu_cases {
            run(name, &mut || case(&mut harness));
        }
    }

    println!(
        "\ntest result: {}. {passed} passed; {} failed",
        if failures.is_empty() { "ok" } else { "FAILED" },
        failures.len()
    );
    if !failures.is_empty() {
        for name in &failures {
            println!("    {name}");
        }
        std::process::exit(1);
    }
}
