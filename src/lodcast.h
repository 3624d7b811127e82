/* lodcast: out-of-core, multi-resolution direct volume rendering.

   The one public header of the engine library (liblodcast.a, `pkg-config
   lodcast`). A volume is preprocessed once into a brick file (.lcv): B^3
   blocks, each with a resolution pyramid L0 (B^3) .. Lmax (1^3), metadata and
   one zstd frame per level. A frame is then rendered by choosing a level per
   block (level-of-detail selection, under a memory budget), making those levels
   resident in a packed device atlas, and ray casting it with OpenCL.

       lc_Source --lc_prep--> FILE.lcv --lc_brick_open--> lc_Brick
       lc_Brick + lc_LodOptions --lc_lod_select--> lc_Selection (a level per block)
       lc_Brick + lc_RenderOptions (+ selection) --lc_render--> lc_Image --lc_image_save_png

   Conventions of every function here:
   - Fallible functions return an int status: LC_OK (0) or a negative LC_E_*
     code, and fill the caller's lc_Err (which may be NULL) with one message
     naming the file and the problem. Constructors return NULL on failure.
   - Results come through out-parameters; whoever receives an object frees it
     with the matching _free/_close function, each of which accepts NULL.
   - After a failure, out-parameters hold nothing to free (NULL or zeroed) and
     no file named by the call has been created or changed, unless a doc block
     says otherwise.
   - The library reads no environment variables and prints nothing on stdout;
     front ends (the lodcast program, the Lua layer) map their environment to
     these options.
   - Positions are world (patient) coordinates in mm, as the input file's
     header places the volume (NRRD space directions and space origin, NIfTI
     sform else qform, MetaImage TransformMatrix and Offset): the centre of
     voxel (i, j, k) is at affine * (i, j, k) + origin (lc_BrickHeader), its
     cell the parallelepiped around it. A file without orientation puts the
     box's corner at 0 and world = voxel units times spacing: its box is
     [0, dims * spacing). Steps are in voxels of the smallest spacing (the
     smallest norm of the affine's columns). */
#ifndef LODCAST_H
#define LODCAST_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ==== Errors ==== */

/* Status codes: stable numbers. */
enum {
  LC_OK = 0,
  LC_E_IO = -1,          /* a file could not be opened, read or written */
  LC_E_FORMAT = -2,      /* a header or data is malformed or inconsistent */
  LC_E_TRUNCATED = -3,   /* a file ends before the data it announces */
  LC_E_UNSUPPORTED = -4,
  LC_E_NOMEM = -5,
  LC_E_RANGE = -6,       /* a size, index or value out of its allowed range */
  LC_E_CORRUPT = -7,     /* a checksum or compressed frame does not verify */
  LC_E_USAGE = -8        /* bad arguments from the caller */
};

/* What a failed call says: its status and one human-readable message. */
typedef struct lc_Err {
  int code;
  char msg[512];
} lc_Err;

/* Name of a status code ("I/O error", ...); never NULL, "unknown error" for
   numbers that are not LC_* codes. */
const char *lc_strerror(int code);

/* Records code and a printf-style message in err (when err is non-NULL) and
   returns code, so error paths stay one line; callbacks (lc_LodCallback) use it
   to report their own failures. */
int lc_fail(lc_Err *err, int code, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Removes every temporary file that lodcast's writers (lc_prep,
   lc_export_nrrd, lc_image_save_png) have created and not yet renamed into
   place or removed: at most 64 at once are known, the rest are left. For a
   SIGINT or SIGTERM handler that then ends the process (by re-raising the
   signal): async-signal-safe, keeps errno, takes no lock. The writers whose
   files it removed fail, and leak their state, if the process goes on. */
void lc_remove_temp_files(void);

/* An 8-bit RGBA image (defined under Images below). */
typedef struct lc_Image lc_Image;

/* ==== Voxels and limits ==== */

typedef enum lc_VoxelType { LC_U8 = 1, LC_I8, LC_U16, LC_I16, LC_U32, LC_I32, LC_F32 } lc_VoxelType;

#define LC_MAX_LEVELS 7            /* B = 64: L0..L6 */
#define LC_MIN_BINS 8              /* histogram bins per block */
#define LC_MAX_BINS 256
#define LC_MAX_AXIS (1u << 20)     /* voxels along one axis of any input */
#define LC_MAX_VOXELS (UINT64_C(1) << 40)
#define LC_MAX_IMAGE_SIDE 8192u    /* width or height of any image */
#define LC_LEVEL_CULLED 255u       /* a selection's mark for a block not drawn */

/* Bytes per voxel of t; 0 for an unknown type. */
size_t lc_voxel_size(lc_VoxelType t);

/* "u8", "i16", ...; "?" for an unknown type. */
const char *lc_voxel_name(lc_VoxelType t);

/* Parses "u8" ... "f32": 0 and *t set, or -1 for an unknown name (*t untouched). */
int lc_voxel_parse(const char *name, lc_VoxelType *t);

/* ==== Volume sources ==== */

/* An input volume opened for streaming z-slices in order (no reader ever holds
   the whole volume). */
typedef struct lc_Source lc_Source;

/* The anatomical frame of world coordinates, when the file names one:
   RAS (+x right, +y anterior, +z superior; NIfTI) or LPS (+x left, +y
   posterior, +z superior; DICOM, ITK). */
typedef enum lc_AnatomicalSpace { LC_SPACE_UNKNOWN = 0, LC_SPACE_RAS = 1, LC_SPACE_LPS = 2 } lc_AnatomicalSpace;

/* "RAS", "LPS" or "unknown". */
const char *lc_space_name(lc_AnatomicalSpace space);

typedef struct lc_SourceInfo {
  uint32_t dims[3];
  double spacing[3];    /* mm per voxel along x, y, z (the norms of affine's columns when oriented) */
  int oriented;         /* the header placed the volume: affine, origin and space below hold it */
  double affine[3][3];  /* row-major; column a is the world step of one voxel along axis a */
  double origin[3];     /* world position of voxel (0, 0, 0)'s centre */
  lc_AnatomicalSpace space;
  lc_VoxelType type;    /* type of the voxels the source yields */
  double value_scale;   /* input value = value_scale * voxel + value_offset (NIfTI scl_*) */
  double value_offset;
  char name[1024];      /* the path or generator spec, for messages */
  char format[16];      /* "nrrd", "nifti", "metaimage", "raw", "generator" */
} lc_SourceInfo;

/* Describes headerless raw input; used when has_dims is set. */
typedef struct lc_RawOptions {
  int has_dims;
  uint32_t dims[3];
  lc_VoxelType type;
  int big_endian;
  double spacing[3];
  uint64_t offset;      /* bytes to skip at the start of the file */
} lc_RawOptions;

/* Opens spec: "gen:marschner-lobb:N", "gen:sphere-shells:X,Y,Z",
   "gen:noise:X,Y,Z[:seed]" or "gen:upscale:F:FILE" for a generator; a raw file
   when raw && raw->has_dims; otherwise by extension (.nrrd/.nhdr, .nii/.nii.gz,
   .mha/.mhd). Every size is checked against overflow, LC_MAX_VOXELS and the
   files' real sizes before anything is allocated. Returns the source (free with
   lc_source_close), or NULL with err naming the file and the problem. */
lc_Source *lc_source_open(const char *spec, const lc_RawOptions *raw, lc_Err *err);

/* What the source holds; valid while s is open. */
const lc_SourceInfo *lc_source_info(const lc_Source *s);

/* Closes s; NULL is fine. */
void lc_source_close(lc_Source *s);

/* ==== Preprocessing ==== */

typedef enum lc_RangeKind {
  LC_RANGE_ALL = 0,         /* map the input's whole value range */
  LC_RANGE_VALUES = 1,      /* clamp to [lo, hi], in input units */
  LC_RANGE_PERCENTILES = 2  /* clamp to the input's lo-th and hi-th percentiles (0..100) */
} lc_RangeKind;

/* prep's --range: which input values the stored codes cover; values outside
   are clamped to its ends. */
typedef struct lc_PrepRange {
  lc_RangeKind kind;
  double lo, hi;            /* values or percentiles, by kind; lo < hi */
} lc_PrepRange;

/* The mapping from input values to the brick file's stored type (u8 for 8-bit
   input, u16 for the rest): input value = offset + scale * stored. */
typedef struct lc_Quant {
  lc_VoxelType stored;      /* LC_U8 or LC_U16 */
  double offset, scale;     /* scale is the quantisation step */
  double min, max;          /* the stored values' range, in input units (the input's, clamped) */
  uint32_t stored_min, stored_max;
  int exact;                /* 1 when every input value is stored without loss */
  lc_PrepRange range;       /* as asked (LC_RANGE_ALL: no clamp) */
  double clamp_lo, clamp_hi;        /* the clamp in input units (percentiles resolved) */
  double input_min, input_max;      /* the input's own range, before the clamp */
  uint64_t clamped_below, clamped_above; /* voxels below clamp_lo, above clamp_hi */
} lc_Quant;

typedef struct lc_PrepOptions {
  uint32_t block;  /* block edge B: 8, 16, 32 or 64 */
  uint32_t bins;   /* histogram bins per block, LC_MIN_BINS..LC_MAX_BINS */
  int zstd_level;  /* 1..19 */
  int threads;     /* compression workers; <= 0 means one per CPU */
  int progress;    /* draw progress bars on stderr when it is a terminal */
  lc_PrepRange range; /* the value range to store (default LC_RANGE_ALL) */
} lc_PrepOptions;

typedef struct lc_PrepStats {
  double seconds, scan_seconds;
  uint64_t input_bytes, file_bytes;
  uint32_t nblocks;
  lc_Quant quant;
} lc_PrepStats;

/* The defaults: B = 16, 32 bins, zstd level 2, one thread per CPU, progress on. */
lc_PrepOptions lc_prep_defaults(void);

/* Parses a --range spec, "LO,HI" (values) or "pA,pB" (percentiles), into out.
   Returns LC_OK, or LC_E_USAGE with a message naming --range (out unchanged)
   for a malformed spec, a bound that is not finite, lo >= hi or a percentile
   outside 0..100. */
int lc_prep_parse_range(const char *spec, lc_PrepRange *out, lc_Err *err);

/* LC_OK, or LC_E_USAGE with a message naming the bad option. */
int lc_prep_check_options(const lc_PrepOptions *opt, lc_Err *err);

/* Preprocesses src into the brick file out_path, reading the source twice (its
   value range first; NaN or Inf is LC_E_RANGE naming the voxel), or three
   times for a --range of percentiles (opt->range). Memory grows
   with dims[0] * dims[1] * B, never with dims[2]. The file is written under a
   unique temporary name beside it and renamed when complete: on failure nothing
   at out_path is created or changed and no temporary file remains. An out_path
   that is the input file (the same path or, by device and inode, the same
   file) is LC_E_USAGE. stats may be NULL. */
int lc_prep(lc_Source *src, const char *out_path, const lc_PrepOptions *opt, lc_PrepStats *stats,
            lc_Err *err);

/* ==== Brick files ==== */

/* The header of a brick file, validated on open. */
typedef struct lc_BrickHeader {
  uint32_t dims[3];
  double spacing[3];                /* the norms of affine's columns */
  double affine[3][3];              /* index -> world, row-major: voxel (i, j, k)'s centre is at */
  double origin[3];                 /* affine * (i, j, k) + origin (version 1 files: diag(spacing), spacing / 2) */
  lc_AnatomicalSpace space;         /* what world's axes mean (version 1 files: unknown) */
  uint32_t version;                 /* of the file's layout (docs/FORMAT.md) */
  lc_VoxelType input_type, stored_type;
  double value_min, value_max;      /* the stored values' range, input units */
  double quant_offset, quant_scale; /* input value = offset + scale * stored */
  uint32_t stored_min, stored_max;  /* histogram range, stored units */
  uint32_t block, levels, bins;     /* B, log2(B) + 1, histogram bins */
  uint32_t grid[3];                 /* blocks per axis */
  uint32_t nblocks;
  uint64_t table_offset, table_bytes, data_offset, data_bytes;
  uint64_t input_bytes;             /* dims product times the input voxel size */
  lc_PrepRange range;               /* prep's --range (LC_RANGE_ALL: none, the default) */
  double clamp_lo, clamp_hi;        /* the clamp in input units, when range.kind != ALL */
  double input_min, input_max;      /* the input's range before the clamp (else value_min/max) */
  uint64_t clamped_below, clamped_above; /* voxels that were clamped up to clamp_lo, down to clamp_hi */
} lc_BrickHeader;

/* One block's metadata (a block-table entry). */
typedef struct lc_BlockMeta {
  uint32_t pos[3];                  /* grid position */
  uint32_t min, max;                /* stored units, over the block's real voxels */
  float mean;
  float rms[LC_MAX_LEVELS];         /* RMS error of each level against L0, stored units */
  uint64_t offset[LC_MAX_LEVELS];   /* frame offset from data_offset */
  uint32_t csize[LC_MAX_LEVELS];    /* frame bytes */
} lc_BlockMeta;

/* An open brick file: header, block table and histograms in memory, and a
   descriptor for the frames. Read-only once open, so any number of threads may
   read levels from one handle at once, each with its own lc_BrickReader. */
typedef struct lc_Brick lc_Brick;

/* Per-thread decoding state: a zstd decoder and a frame buffer that grows to the
   largest frame read. One thread at a time. */
typedef struct lc_BrickReader lc_BrickReader;

/* Opens and validates a brick file: magic, version, header CRC, every size
   against overflow and the file's real size, the table's CRC, Z-order and frame
   bounds, all before allocating. Returns the handle (close with lc_brick_close)
   or NULL with err naming the file and the problem. */
lc_Brick *lc_brick_open(const char *path, lc_Err *err);

/* Closes b; NULL is fine. A renderer still streaming from the file (its I/O
   workers fill the cache between frames) keeps it open until it moves to
   another volume or is freed; the handle must not be used after this call. */
void lc_brick_close(lc_Brick *b);

/* The header; valid while b is open. */
const lc_BrickHeader *lc_brick_header(const lc_Brick *b);

/* The path b was opened with; valid while b is open. */
const char *lc_brick_path(const lc_Brick *b);

/* A number unique to this open file within the process, never 0: what
   renderers key the resident atlas on. */
uint64_t lc_brick_id(const lc_Brick *b);

/* Metadata of table entry `entry` (Z-order, 0..nblocks-1; not checked). */
const lc_BlockMeta *lc_brick_block(const lc_Brick *b, uint32_t entry);

/* The header's `bins` histogram counts of table entry `entry` (not checked). */
const uint32_t *lc_brick_histogram(const lc_Brick *b, uint32_t entry);

/* Table entry of the block at row-major grid index x + gx * (y + gy * z) (not checked). */
uint32_t lc_brick_entry_of(const lc_Brick *b, uint32_t index);

/* A reader (free with lc_brick_reader_free), or NULL when out of memory. */
lc_BrickReader *lc_brick_reader_new(void);

/* Frees rd; NULL is fine. */
void lc_brick_reader_free(lc_BrickReader *rd);

/* Bytes of one decoded level: (B >> level)^3 stored voxels. */
uint64_t lc_brick_level_bytes(const lc_BrickHeader *h, int level);

/* Decodes level `level` of table entry `entry` into the caller's dst
   (lc_brick_level_bytes bytes, x fastest, host byte order), verifying the
   frame's checksum and size. Thread-safe on one b: the frame is read with pread
   and decoded with rd, which no other thread may be using (NULL: a reader is
   made for this call alone, at the cost of a decoder's set-up). On failure dst
   is undefined and err names the file, block and level. */
int lc_brick_read_level(const lc_Brick *b, lc_BrickReader *rd, uint32_t entry, int level, void *dst,
                        lc_Err *err);

/* The world axis-aligned bounds of h's volume (its box through the affine) and
   the world position of the box's centre. */
void lc_brick_world_bounds(const lc_BrickHeader *h, double lo[3], double hi[3]);
void lc_brick_world_centre(const lc_BrickHeader *h, double centre[3]);

/* Real voxel extent of the block at grid position pos: B, or less at the far edges. */
void lc_brick_block_extent(const lc_BrickHeader *h, const uint32_t pos[3], uint32_t ext[3]);

/* Voxels per axis of the whole volume at one level: ceil(dims / 2^level). */
void lc_brick_level_dims(const lc_BrickHeader *h, int level, uint32_t out[3]);

/* Writes the volume at one uniform level to out_path as an attached-header raw
   NRRD (little-endian, the stored type, spacing scaled by 2^level, or for a
   volume its file placed, space directions scaled by 2^level with the space
   and origin of the level's voxel 0, the quantisation as key/value pairs); at L0 these are the input's voxels after the
   stored-type mapping. Streams one row of blocks at a time. Written under a
   unique temporary name beside it and renamed: on failure nothing is left at
   out_path. An out_path that is b's own file is LC_E_USAGE. */
int lc_export_nrrd(lc_Brick *b, int level, const char *out_path, lc_Err *err);

/* ==== The whole volume's histogram and units ==== */

/* A histogram of the whole volume's L0 voxels, in input units. */
typedef struct lc_Histogram {
  uint32_t bins;
  uint64_t *counts;          /* bins counts */
  double *edges;             /* bins + 1, non-decreasing: bin i holds the values in [edges[i], edges[i + 1]);
                                a bin of no stored value (a stored range narrower than the bins) is empty */
  uint64_t total;            /* the sum of counts: every voxel of the volume */
} lc_Histogram;

/* The whole volume's histogram in `bins` bins (0: the file's own count per
   block), summed from the block histograms of b's table: no voxel is read.
   Output bin j merges the file's bins floor(j N / bins) .. floor((j + 1) N /
   bins) - 1 of N, so its count is exact and its edges are file bin edges
   (offset + scale * the bin's first stored value): unequal when bins does not
   divide N. More bins than N is LC_E_USAGE naming the file; LC_E_NOMEM. On
   failure *out is zeroed. Free with lc_histogram_free. */
int lc_brick_volume_histogram(const lc_Brick *b, uint32_t bins, lc_Histogram *out, lc_Err *err);

/* Frees h's arrays and zeroes it; safe twice. */
void lc_histogram_free(lc_Histogram *h);

/* The value (input units) below which p percent (0..100, clamped) of the
   voxels lie, linear inside the bin where the cumulative count reaches p: exact
   to within that bin's width. 0 gives edges[0], 100 the last non-empty bin's end. */
double lc_histogram_percentile(const lc_Histogram *h, double p);

/* The units of a volume's values. The brick file records none: lc_volume_units
   reads them off the header. */
typedef enum lc_Units { LC_UNITS_NONE = 0, LC_UNITS_HU = 1 } lc_Units;

/* LC_UNITS_HU (a CT in Hounsfield units) when the input voxel type is an
   integer one (whatever NIfTI scaling maps it to) and the input's minimum
   before prep's --range clamp lies in [-3072, -900] (air is -1000; scanners
   pad outside the field of view with -1024, -2000 or -3024) and its maximum in
   [0, 32767]; else LC_UNITS_NONE (u8 data, float data, a CT stored with air
   at 0). */
lc_Units lc_volume_units(const lc_BrickHeader *h);

/* "HU" or "none". */
const char *lc_units_name(lc_Units u);

/* Parses "HU" or "none": 0 and *out set, or -1 (out untouched). */
int lc_units_parse(const char *name, lc_Units *out);

/* ==== Transfer functions ==== */

#define LC_TF_MAX_POINTS 256
#define LC_TF_DEFAULT_SIZE 1024   /* the least table lc_RenderOptions.tf_size = 0 makes */
#define LC_TF_MAX_SIZE 65536

/* What a TF's point values are in: fractions of the volume's range
   [min, max], input units, or the data's own units where the volume has any
   (lc_volume_units: HU for a CT in Hounsfield units; input units then) and
   fractions where it has none. lc_tf_for_volume settles LC_TF_DATA_UNITS for
   one volume. */
typedef enum lc_TfUnits { LC_TF_NORMALISED = 0, LC_TF_INPUT = 1, LC_TF_DATA_UNITS = 2 } lc_TfUnits;

/* Piecewise-linear RGBA over the value normalised to [0, 1] between the data's
   minimum and maximum (or over raw input units), held constant beyond the end
   points; straight (not premultiplied) colour; opacity for a step of one voxel. */
typedef struct lc_TF {
  int npoints;
  int raw_units;                       /* what the renderers read: point values are input units, not [0, 1] */
  lc_TfUnits units;                    /* as asked; LC_TF_DATA_UNITS reads as normalised until lc_tf_for_volume */
  double value[LC_TF_MAX_POINTS];      /* non-decreasing */
  double rgba[LC_TF_MAX_POINTS][4];    /* each in [0, 1] */
} lc_TF;

/* Builds *tf from n points {value, r, g, b, a}: values finite and non-decreasing,
   components in [0, 1], 1 <= n <= LC_TF_MAX_POINTS; units as lc_TfUnits (0 and 1,
   the raw_units flag of old, keep their meaning). On failure *tf is unspecified. */
int lc_tf_init(lc_TF *tf, const double (*points)[5], int n, lc_TfUnits units, lc_Err *err);

/* Settles tf->raw_units for volume b: input units for LC_TF_INPUT, and for
   LC_TF_DATA_UNITS when b's values have units (lc_volume_units); else normalised. */
void lc_tf_for_volume(lc_TF *tf, const lc_Brick *b);

/* Fills *tf with a preset without a volume to go by: "ct-skin", "ct-bone",
   "ct-skin-bone" and "mri" as fractions of the range (tuned on the bundled u8
   chest), the HU-only CT presets ("ct-soft-tissue", "ct-lung", "ct-vessels") in
   HU. LC_E_USAGE naming the known presets when there is no such one, or when
   the preset reads a volume's histogram (the "auto-*" ones). */
int lc_tf_preset(lc_TF *tf, const char *name, lc_Err *err);

/* Fills *tf with preset `name` as it is for volume b: in a volume in HU every
   "ct-*" preset has its HU definition (window values after 3D Slicer's CT
   presets); in one without units the fraction presets are as lc_tf_preset's,
   the HU-only ones are LC_E_USAGE naming b and its range, and the "auto-*"
   presets are placed at percentiles of b's whole-volume histogram
   (lc_brick_volume_histogram). LC_E_USAGE for an unknown name. */
int lc_tf_preset_for(lc_TF *tf, const char *name, const lc_Brick *b, lc_Err *err);

/* lc_tf_preset_for for data in `units` without a volume: LC_UNITS_HU gives the
   HU definitions; the "auto-*" presets, which need a histogram, are LC_E_USAGE. */
int lc_tf_preset_in(lc_TF *tf, const char *name, lc_Units units, lc_Err *err);

/* The preset names, comma-separated (a static string). */
const char *lc_tf_preset_names(void);

/* RGBA at normalised value v, evaluated exactly, for a volume whose input range
   is [vmin, vmax] (used when the TF is in raw units). */
void lc_tf_eval(const lc_TF *tf, double v, double vmin, double vmax, double rgba[4]);

/* How lc_tf_plot draws. */
typedef struct lc_TfPlotOptions {
  uint32_t width, height;    /* at least 240 x 140 */
  uint32_t bins;             /* histogram bins (lc_brick_volume_histogram); 0: the file's */
  int has_range;             /* plot [lo, hi] (input units) instead of the volume's range */
  double lo, hi;
  const char *title;         /* a line at the top; may be NULL */
} lc_TfPlotOptions;

/* 640 x 360, the file's bins, the volume's range, no title. */
lc_TfPlotOptions lc_tf_plot_defaults(void);

/* tf over b's whole-volume histogram, as users design TFs: log counts as grey
   bars (right axis in decades), the opacity curve (left axis, 0..1) with the
   TF's points in their colours, a colour bar of the TF's colour and of that
   colour at a one-voxel step's opacity over black, the value axis in input
   units named by lc_volume_units. tf is evaluated as the renderers do (settle
   LC_TF_DATA_UNITS with lc_tf_for_volume first). A new opaque image (free
   with lc_image_free), or NULL with err set: a size out of range
   (LC_E_RANGE), a bad range or bin count (LC_E_USAGE), LC_E_NOMEM. */
lc_Image *lc_tf_plot(const lc_Brick *b, const lc_TF *tf, const lc_TfPlotOptions *opt, lc_Err *err);

/* ==== Cameras ==== */

/* Look-at camera (OpenGL's convention): f = normalize(target - eye),
   r = normalize(f x up), u = r x f; perspective with a vertical field of view,
   or orthographic with a view height. */
typedef struct lc_Camera {
  double eye[3], target[3], up[3];
  double fov;          /* vertical field of view in degrees (perspective) */
  double ortho_height; /* view height in world units (orthographic) */
  int ortho;
} lc_Camera;

/* LC_OK, or LC_E_USAGE saying what is wrong: not finite, eye == target, up
   parallel to the view, fov outside (0, 180), ortho_height not positive. */
int lc_camera_check(const lc_Camera *cam, lc_Err *err);

/* The six sides a volume is seen from, as 3D Slicer names them. */
typedef enum lc_View {
  LC_VIEW_ANTERIOR, LC_VIEW_POSTERIOR, LC_VIEW_LEFT, LC_VIEW_RIGHT, LC_VIEW_SUPERIOR, LC_VIEW_INFERIOR
} lc_View;

/* Parses "anterior", "posterior", "left", "right", "superior", "inferior":
   0 and *out set, or -1 (*out untouched). */
int lc_view_parse(const char *name, lc_View *out);

/* The view names, comma-separated (a static string). */
const char *lc_view_names(void);

/* What lc_camera_frame frames, and how. */
typedef struct lc_FrameOptions {
  lc_View view;
  double fov;          /* perspective, degrees in (0, 180); ignored when ortho */
  int ortho;           /* orthographic: ortho_height is set to hold the box */
  double margin;       /* > 0: the box's larger side in view takes 1 / margin of the view's height */
  double aspect;       /* width / height of the image, > 0: a wider box is fitted across */
  int has_box;         /* frame [box_lo, box_hi] (world) instead of the whole volume */
  double box_lo[3], box_hi[3];
} lc_FrameOptions;

/* fov 30, margin 1.1, aspect 1, the whole volume, perspective. */
lc_FrameOptions lc_frame_defaults(lc_View view);

/* A camera that looks at the world box (the volume's bounds, or opt's box)
   from the view's side along a world axis, target at its centre, far enough
   for the whole box to be in view: from anterior, posterior, left and right
   with superior up, from superior and inferior with anterior up (as 3D Slicer
   shows them). The sides are those of h's anatomical space; a volume whose
   space is unknown is taken as RAS. LC_OK and *out, or LC_E_USAGE naming the
   bad option (*out untouched). */
int lc_camera_frame(const lc_BrickHeader *h, const lc_FrameOptions *opt, lc_Camera *out, lc_Err *err);

/* ==== Level of detail ==== */

typedef enum lc_LodPolicy { LC_LOD_FIXED, LC_LOD_TF, LC_LOD_VIEW, LC_LOD_HYBRID, LC_LOD_CALLBACK } lc_LodPolicy;

/* A block's class under a TF: fully transparent over its value range, one
   constant colour there, or anything else. */
typedef enum lc_TfClass { LC_TF_TRANSPARENT, LC_TF_HOMOGENEOUS, LC_TF_VARYING } lc_TfClass;

/* What a policy knows of one block (what callback policies are given). */
typedef struct lc_BlockInfo {
  uint32_t index;            /* row-major block index */
  uint32_t pos[3];           /* grid position */
  double centre[3];          /* world (mm) */
  double min, max, mean;     /* normalised values, [0, 1] over the volume's range */
  const uint32_t *hist;      /* bins counts of the block's L0 voxels */
  uint32_t bins;
  double rms[LC_MAX_LEVELS]; /* normalised RMS error of each level against L0 */
  int levels;                /* levels the block has */
  double distance;           /* eye to centre (mm) */
  double screen_size;        /* pixels covered by one L0 voxel (its bounding sphere's diameter) */
  int in_view;               /* 0 when the block is outside the view frustum */
  lc_TfClass tf_class;
  double zeta;               /* TF significance, thesis eq. 3.7 */
} lc_BlockInfo;

/* A policy written elsewhere (a Lua function, say): sets *level to a level of
   the block or to -1 to cull it. Returns LC_OK, or a status with err set (the
   selection then fails with that status and message). */
typedef int (*lc_LodCallback)(void *ctx, const lc_BlockInfo *block, int *level, lc_Err *err);

typedef struct lc_LodOptions {
  lc_LodPolicy policy;
  double threshold;          /* tf: zeta * rms; view: pixels; hybrid: zeta * rms * pixels */
  int level;                 /* fixed */
  double budget_mb;          /* the renderer's atlas for the selection, 2^20 bytes per MB: the
                                selected bricks at the stored voxel size and each culled block's
                                coarsest level (II's stand-in), in whole L0 slots; <= 0: none */
  int budget_no_fill;        /* 0: bytes the policy's choice leaves in the budget are spent refining
                                blocks, best error per byte first (fill); 1: the budget is a cap
                                that only coarsens the policy's choice where it is over */
  const lc_TF *tf;
  lc_Camera camera;
  uint32_t width, height;
  lc_LodCallback callback;   /* LC_LOD_CALLBACK */
  void *callback_ctx;
} lc_LodOptions;

typedef struct lc_Selection {
  uint8_t *levels;           /* per row-major block: a level, or LC_LEVEL_CULLED; lc_selection_free frees it */
  uint32_t nblocks;
  uint32_t blocks_per_level[LC_MAX_LEVELS];
  uint32_t culled;
  uint64_t bytes;            /* of the selected levels; culled blocks count zero */
  uint64_t full_bytes;       /* every block at L0 */
  double data_reduction;     /* full_bytes / bytes (infinite when everything is culled) */
  double ms;                 /* time the selection took */
  int cached;                /* 1 when an lc_LodCache gave it back from an earlier selection */
} lc_Selection;

/* Selects a level per block of b under opt, reading only block metadata. A
   budget below the coarsest possible selection is LC_E_RANGE naming both
   sizes; a callback's failure is passed on. On failure out->levels is NULL. */
int lc_lod_select(const lc_Brick *b, const lc_LodOptions *opt, lc_Selection *out, lc_Err *err);

/* Frees s->levels; safe twice. */
void lc_selection_free(lc_Selection *s);

/* The last LC_LOD_CACHE_ENTRIES selections made through it (an animation with
   a few prefetched frames finds each frame's selection there), each with what
   it was made from: the brick, the policy and its options, and of the TF, the
   camera and the image size only what the policy reads (tf: not the camera or
   the size; view: not the TF; fixed: only the TF, under a budget). Callback
   policies are never cached: a function may read anything. A selection made
   anew under a policy that reads the TF takes each block's TF class and zeta
   (eq. 3.7) from the cache when the TF is the last one's, as a moving camera
   under the hybrid policy does. One thread at a time; it holds
   (LC_LOD_CACHE_ENTRIES + 9) times nblocks bytes at most. */
typedef struct lc_LodCache lc_LodCache;

#define LC_LOD_CACHE_ENTRIES 8

/* An empty cache (free with lc_lod_cache_free), or NULL when out of memory. */
lc_LodCache *lc_lod_cache_new(void);

/* Frees the cache and its selections; NULL is fine. */
void lc_lod_cache_free(lc_LodCache *c);

/* lc_lod_select through c: a copy of an earlier selection made from the same
   inputs (out->cached = 1, out->ms the look-up's time), or a new one, which c
   then remembers in place of the one used longest ago. Fails as lc_lod_select
   does, for the same options; c may be NULL (no cache). */
int lc_lod_select_cached(lc_LodCache *c, const lc_Brick *b, const lc_LodOptions *opt, lc_Selection *out,
                         lc_Err *err);

/* Parses "fixed", "tf", "view", "hybrid": 0 and *out set, or -1 for anything else. */
int lc_lod_policy_parse(const char *name, lc_LodPolicy *out);

/* The name lc_lod_policy_parse reads for policy; "function" for callbacks. Never NULL. */
const char *lc_lod_policy_name(lc_LodPolicy policy);

/* The threshold a front end uses when none is given, per policy (it means
   something different to each; see lc_LodOptions); 0 for fixed and callbacks. */
double lc_lod_default_threshold(lc_LodPolicy policy);

/* ==== Rendering ==== */

typedef enum lc_Sampling { LC_NB = 0, LC_II = 1 } lc_Sampling;

/* When a frame is drawn: once every block it wants is resident (complete: the
   same selection always gives the same pixels), or now with what is resident,
   coarser levels standing in while the wanted ones stream in (progressive). */
typedef enum lc_RenderMode { LC_COMPLETE = 0, LC_PROGRESSIVE = 1 } lc_RenderMode;

/* A frame to come, whose bricks are read ahead (below the current frame's). */
typedef struct lc_Prefetch {
  const uint8_t *levels;     /* its selection: per row-major block a level or LC_LEVEL_CULLED */
  lc_Camera camera;          /* its camera: nearer blocks are read first */
} lc_Prefetch;

/* Lighting of each sample (on: 1): Blinn-Phong by a white light at the eye
   (a headlight, its direction the ray's own, so per pixel in perspective),
   two-sided, the normal the value's gradient (central differences one L0
   voxel apart through the frame's reconstruction, in world units: anisotropic
   spacing respected). A sample's straight colour c becomes
   min(1, c (ambient + diffuse |n.v|) + specular |n.v|^shininess); where the
   gradient is zero, |n.v| = 1 and there is no specular term. Coefficients in
   [0, 1], shininess in [0, 128]. */
typedef struct lc_Shading {
  int on;
  double ambient, diffuse, specular, shininess;
} lc_Shading;

/* VTK's and ParaView's lighting (vtkVolumeProperty): on, ambient 0.1, diffuse
   0.7, specular 0.2, shininess (specular power) 10. */
lc_Shading lc_shading_defaults(void);

/* Opacity by gradient magnitude (on: 1): the TF's opacity times a linear ramp
   of |gradient| in data (input) units per world unit (mm), 0 at lo and below,
   1 at hi and above (a step at lo when lo == hi), before the step's opacity
   correction; 0 <= lo <= hi. */
typedef struct lc_GradientOpacity {
  int on;
  double lo, hi;
} lc_GradientOpacity;

/* What one frame is rendered with. */
typedef struct lc_RenderOptions {
  uint32_t width, height;
  lc_Camera camera;
  const lc_TF *tf;
  uint32_t tf_size;          /* baked table entries, 2..LC_TF_MAX_SIZE; 0 (the default): 8 per
                                narrowest gap between the TF's points, at least LC_TF_DEFAULT_SIZE and
                                at most LC_TF_MAX_SIZE (lc_render_tf_size) */
  double step;               /* voxels of the smallest spacing, 0.001..1000 */
  lc_Sampling sampling;      /* NB, or II across blocks of different levels */
  int level;                 /* uniform level when levels is NULL */
  const uint8_t *levels;     /* per row-major block a level or LC_LEVEL_CULLED (a selection's levels); may be NULL */
  double background[3];
  double ert;                /* early ray termination at this opacity, (0, 1]; 1 turns it off */
  lc_RenderMode mode;
  const lc_Prefetch *prefetch; /* the frames to come, nearest in time first; may be NULL */
  uint32_t nprefetch;
  int adaptive;              /* step 2^level times further in coarse blocks (thesis eq. 3.26-3.27),
                                limited at block exits, opacity corrected per step length; the
                                CPU reference ignores it */
  double atlas_mb;           /* a new atlas gets a quarter more room than its selection, for the
                                next frames' refinements, but never beyond this (the LOD budget,
                                which keeps the selection within it); an atlas larger than this is
                                made anew; <= 0: none */
  int progress;              /* a progress bar on stderr for a frame that takes over a second, when
                                stderr is a terminal (the frame is then cast in bands of rows) */
  lc_Shading shading;        /* off by default; with it or gradient_opacity the OpenCL renderer runs
                                its gradient kernel, built on first use */
  lc_GradientOpacity gradient_opacity; /* off by default */
  int jitter;                /* each pixel's first sample at a fixed fraction of a step in [0, 1)
                                from the entry, a hash of the pixel's coordinates, not at 1/2: the
                                same image every time, without wood-grain rings */
  int preintegrate;          /* each sample takes the segment from the previous sample (Engel et al.
                                2001): the TF integrated over the values between the two, so a
                                feature narrower than a step is not missed; a ray's first sample
                                (and the first after skipped space, where the skipped sample is
                                fetched) has its own segment. The OpenCL renderer looks segments
                                up in LC_PREINT_SIZE^2 tables (its pre-integrated kernel, built on
                                first use); the CPU reference integrates each one in double */
} lc_RenderOptions;

/* Pre-integrated tables: entries per axis over the normalised value (a
   table of 256^2 RGBA floats is 1 MiB; an adaptive frame of a volume with
   L0..L4 takes 5). One entry per stored value of u8 data whose values span
   0..255; on u16 (and u8 over a narrower range) a feature narrower than a
   table cell is spread over that cell, bilinearly, its integral kept by the
   entries across it: blurred by a cell, not missed. 512^2 would be 4 MiB per
   table and four times the bake. */
#define LC_PREINT_SIZE 256u

/* No ray takes more samples than this (lc_RenderStats.rays_capped counts the
   rays stopped there): a bound on the work of a frame however fine the step
   is against the volume's extent (a step of 0.5 crosses a 8192^3 volume's
   diagonal in 28,378). */
#define LC_MAX_SAMPLES_PER_RAY (1u << 18)

/* What a frame did with the stream of bricks from the file. */
typedef struct lc_StreamFrameStats {
  uint64_t bytes_read;       /* compressed bytes the I/O workers read since the previous frame */
  uint64_t cache_hits, cache_misses; /* bricks this frame found / did not find decoded in RAM */
  uint32_t blocks_uploaded;  /* bricks written to the device atlas */
  uint32_t upload_writes;    /* the writes they took: bricks side by side in the atlas share one */
  uint64_t bytes_uploaded;
  uint32_t table_writes;     /* block-table entries written to the device */
  double ms_wait_io;         /* time the frame waited for the workers */
  double atlas_fill;         /* share of the atlas the placed bricks take */
  double atlas_fragmentation; /* share of the atlas's free space outside whole free slots (what a
                                 full-resolution brick cannot use) */
  uint32_t bricks_moved;     /* slid down the atlas by a compaction this frame */
  uint64_t bytes_moved;
  double wanted_fraction;    /* share of the blocks at their wanted level (1 in complete mode) */
  uint64_t cache_bytes;      /* RAM the decoded levels take after the frame: the cache (with its
                                bookkeeping) and the pinned coarse levels */
} lc_StreamFrameStats;

/* What one frame reports. */
typedef struct lc_RenderStats {
  double ms_select, ms_upload, ms_render, ms_readback, ms_total;
  uint64_t samples;
  uint64_t samples_blended;  /* II samples that weighed all 8 blocks (near faces between levels);
                                the rest took one trilinear fetch */
  uint32_t blocks_per_level[LC_MAX_LEVELS];
  uint32_t culled;
  uint64_t atlas_bytes;
  int atlas_rebuilt;         /* the atlas was made anew (new volume, no room for the change, or over atlas_mb) */
  int atlas_compacted;       /* its bricks were slid down to make room (fragmentation, not size) */
  int atlas_reused;          /* the atlas from the previous frame was kept as it was */
  int tf_reused;             /* the previous frame's baked TF tables served (same TF, range, step, size) */
  uint64_t rays_in_volume;   /* rays that cross the volume's box */
  uint64_t rays_capped;      /* rays stopped at LC_MAX_SAMPLES_PER_RAY samples */
  lc_StreamFrameStats stream;
} lc_RenderStats;

/* Defaults: 512 x 512, step 0.5, II, level 0, black, ERT 0.99, table 1024,
   complete mode; the caller sets the camera and the TF. */
lc_RenderOptions lc_render_defaults(void);

/* Checks what does not depend on a volume (size, step, ERT, TF, table size,
   sampling, background, shading, gradient opacity): LC_OK, or LC_E_USAGE
   naming the bad option. */
int lc_render_check_options(const lc_RenderOptions *opt, lc_Err *err);

/* An OpenCL device with the ray casting kernels and, across frames, the packed
   brick atlas of the last volume and selection rendered, and the stream of that
   volume's bricks: I/O workers reading and decoding them into a RAM cache
   behind the render thread. One thread at a time. */
typedef struct lc_Renderer lc_Renderer;

/* Where a renderer's device and kernels come from. */
typedef struct lc_RendererConfig {
  const char *device;        /* device index counted over all platforms, or a case-insensitive
                                substring of "platform / device"; NULL or "" for the first */
  const char *kernel_dir;    /* folder holding lc_shared.h and raycast.cl (an installed copy:
                                `pkg-config --variable=kerneldir lodcast`) */
  int verbose;               /* print the device chosen on stderr */
  double cache_mb;           /* RAM for decoded bricks, 2^20 bytes per MB (beside the pinned coarse
                                levels); <= 0: LC_DEFAULT_CACHE_MB */
  int io_threads;            /* I/O and decode workers; <= 0: one per CPU */
} lc_RendererConfig;

#define LC_DEFAULT_CACHE_MB 512.0

/* Opens the device and loads the kernel source (built on first use). Returns the
   renderer (free with lc_renderer_free), or NULL with err set (a device that does
   not match lists the devices there are); nothing is left open then. */
lc_Renderer *lc_renderer_new(const lc_RendererConfig *cfg, lc_Err *err);

/* Releases the renderer, its device objects and its atlas; NULL is fine. */
void lc_renderer_free(lc_Renderer *r);

/* "platform / device" of the renderer; valid while r lives. */
const char *lc_renderer_device(const lc_Renderer *r);

/* Renders one frame of b under opt: *out is a new image (free with
   lc_image_free), stats (may be NULL) what it cost. Only the blocks whose level
   differs from the previous frame's are uploaded (from the cache, through a
   small stage); the
   I/O workers read what the cache lacks, nearest blocks first. A selection whose
   atlas does not fit the device is LC_E_NOMEM naming both sizes; a brick that
   cannot be read fails the frame with a message naming it. On failure *out is
   NULL and the renderer stays usable. The renderer keeps b's file open for its
   workers until it renders another volume or is freed. */
int lc_render(lc_Renderer *r, lc_Brick *b, const lc_RenderOptions *opt, lc_Image **out,
              lc_RenderStats *stats, lc_Err *err);

/* ==== The CPU reference renderer ==== */

/* The same optical model in double precision, at L0 with trilinear
   reconstruction, one thread per CPU: the ground truth for error figures. */
typedef struct lc_Reference lc_Reference;

/* Decodes b's L0 into memory (dims product times the stored voxel size; b is
   needed only during this call). Returns the reference (free with
   lc_reference_free) or NULL with err set. */
lc_Reference *lc_reference_new(lc_Brick *b, lc_Err *err);

/* Frees ref; NULL is fine. */
void lc_reference_free(lc_Reference *ref);

/* Renders a frame with opt (levels and sampling are ignored). *out is a new image
   the caller frees; NULL on failure. stats may be NULL. */
int lc_reference_render(lc_Reference *ref, const lc_RenderOptions *opt, lc_Image **out,
                        lc_RenderStats *stats, lc_Err *err);

/* ==== Images ==== */

/* Straight RGBA, 4 bytes a pixel, row 0 at the top, x fastest: pixel (x, y)
   starts at rgba[4 * ((size_t)y * width + x)]. */
struct lc_Image {
  uint32_t width, height;
  uint8_t *rgba;
};

/* A w x h image of zeros (transparent black); w and h in 1..LC_MAX_IMAGE_SIDE,
   else LC_E_RANGE. Free with lc_image_free; NULL with err set on failure. */
lc_Image *lc_image_new(uint32_t w, uint32_t h, lc_Err *err);

/* Frees the image and its pixels; NULL is fine. */
void lc_image_free(lc_Image *img);

/* Encodes img as a PNG in memory: RGB when every alpha is 255, else RGBA; no time
   or text chunks, so the same pixels always give the same bytes. On success *out
   (malloc'ed; the caller frees it) and *len hold the file; on failure *out is
   NULL and *len 0. */
int lc_image_encode_png(const lc_Image *img, uint8_t **out, size_t *len, lc_Err *err);

/* Writes img as a PNG to path, through a unique temporary file beside it renamed into place: on
   failure neither path nor its temporary is left (an older file at path is
   untouched). */
int lc_image_save_png(const lc_Image *img, const char *path, lc_Err *err);

/* Loads a PNG of any colour type and depth as RGBA8 (palettes and grey expanded,
   16-bit scaled, tRNS as alpha; no gamma correction). Sizes are checked against
   LC_MAX_IMAGE_SIDE before allocating; not a PNG is LC_E_FORMAT, an early end
   LC_E_TRUNCATED, corrupt data LC_E_CORRUPT. Free with lc_image_free; NULL on
   failure. */
lc_Image *lc_image_load_png(const char *path, lc_Err *err);

/* Copies src into dst with its top-left corner at (x, y) (no blending), clipped. */
void lc_image_blit(lc_Image *dst, const lc_Image *src, int x, int y);

/* Sets the w x h rectangle at (x, y) to rgba, clipped. */
void lc_image_fill_rect(lc_Image *img, int x, int y, int w, int h, const uint8_t rgba[4]);

/* Sets the pixels of the line from (x0, y0) to (x1, y1), both ends included, to
   rgba (one pixel wide, no blending), clipped; the work is bounded by the image. */
void lc_image_draw_line(lc_Image *img, int x0, int y0, int x1, int y1, const uint8_t rgba[4]);

/* Draws text (a built-in 5x7 font, printable ASCII, others as '?') with its
   top-left corner at (x, y), each font pixel a scale x scale square, clipped.
   Returns the width drawn (lc_text_width); 0 and nothing drawn when scale < 1
   or text is NULL. */
int lc_image_draw_text(lc_Image *img, int x, int y, const char *text, int scale, const uint8_t rgba[4]);

/* Width in pixels text takes at scale; 0 for empty or NULL text or scale < 1. */
int lc_text_width(const char *text, int scale);

/* Height in pixels of a line of text at scale. */
int lc_text_height(int scale);

/* ==== Image error ==== */

typedef struct lc_DiffStats {
  uint32_t width, height;
  double de76_mean, de76_p99, de76_max;       /* CIE76 Delta E (thesis eq. 2.8) over the pixels */
  double de2000_mean, de2000_p99, de2000_max; /* CIEDE2000, kL = kC = kH = 1 */
  double rmse;                                /* over R, G and B, in 0..255 units */
  double psnr;                                /* 20 log10(255 / rmse) dB; INFINITY when identical */
} lc_DiffStats;

/* Compares a and b pixel by pixel, R, G, B as sRGB under D65 (alpha ignored);
   p99 is the 99th percentile by nearest rank. When de76 is non-NULL it receives
   width * height per-pixel CIE76 values, row 0 first. Images of different sizes
   are LC_E_USAGE giving both; after a failure *out and de76 are unspecified. */
int lc_image_diff(const lc_Image *a, const lc_Image *b, lc_DiffStats *out, float *de76, lc_Err *err);

/* A heat map of w x h per-pixel Delta E values (row 0 first) on a perceptual
   colour map from 0 to scale_max (above and NaN clamp to its top), with a legend
   on the right; opaque, wider than w, at least the legend's height. scale_max
   must be finite and > 0 (LC_E_USAGE); too wide a result is LC_E_RANGE. Free with
   lc_image_free; NULL with err set on failure. */
lc_Image *lc_heatmap(const float *de, uint32_t w, uint32_t h, double scale_max, lc_Err *err);

#ifdef __cplusplus
}
#endif

#endif
