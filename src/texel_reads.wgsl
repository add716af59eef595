// The measuring build (`TexelReadCountPlugin`, `src/texel_reads.rs`): every depth texel a
// stage loads adds one to this counter; otherwise counting compiles to nothing. Imported
// by the stages that read depth.
#define_import_path bevy_multilayer_ssao::texel_reads

#ifdef COUNT_TEXEL_READS
@group(1) @binding(0) var<storage, read_write> texel_reads: atomic<u32>;
fn count_texel_reads(n: u32) {
    atomicAdd(&texel_reads, n);
}
#else
fn count_texel_reads(n: u32) {}
#endif
