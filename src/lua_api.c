#include "lua_api.h"

#include <lauxlib.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lodcast.h"
#include "lua_aux.h"
#include "lua_lod.h"
#include "lua_progress.h"
#include "lua_video.h"
#include "paths.h"

#define VOLUME "lodcast.Volume"
#define RENDERER "lodcast.Renderer"
#define IMAGE "lodcast.Image"
#define TF LC_LUA_TF
#define CAMERA "lodcast.Camera"
#define HOLD "lodcast.Hold"
#define HISTOGRAM "lodcast.Histogram"

/* A NULL handle is a closed object: each constructor makes the userdata
   closed first and opens it last, so an error in between leaks nothing.
   busy counts the calls using the object (hold), during which close is an
   error: Lua code they run (a LOD policy, an options table's __index) could
   otherwise free what they are using. */
typedef struct LVolume { lc_Brick *brick; lc_Reference *reference; lc_LodCache *lod_cache; int busy; } LVolume;
typedef struct LRenderer { lc_Renderer *renderer; uint32_t width, height; lc_RenderMode mode; int busy; } LRenderer;
typedef struct LImage { lc_Image *image; } LImage;

#define tovolume(L, i) ((LVolume *)luaL_checkudata(L, i, VOLUME))
#define torenderer(L, i) ((LRenderer *)luaL_checkudata(L, i, RENDERER))
#define toimage(L, i) ((LImage *)luaL_checkudata(L, i, IMAGE))
#define totf(L, i) ((lc_TF *)luaL_checkudata(L, i, TF))
#define tocamera(L, i) ((lc_Camera *)luaL_checkudata(L, i, CAMERA))

static int closed_error(lua_State *L, const char *type)
{
  return luaL_error(L, "attempt to use a closed %s", type);
}

static lc_Brick *checkvolume(lua_State *L, int i)
{
  LVolume *v = tovolume(L, i);
  if (!v->brick) closed_error(L, VOLUME);
  return v->brick;
}

static LRenderer *checkrenderer(lua_State *L, int i)
{
  LRenderer *r = torenderer(L, i);
  if (!r->renderer) closed_error(L, RENDERER);
  return r;
}

static lc_Image *checkimage(lua_State *L, int i)
{
  LImage *im = toimage(L, i);
  if (!im->image) closed_error(L, IMAGE);
  return im->image;
}

static const lc_BrickHeader *volume_header(lua_State *L) { return lc_brick_header(checkvolume(L, 1)); }

/* The object's calls in progress: one hold per call, ended when the calling C
   function returns or raises (a to-be-closed slot on its stack). */
typedef struct Hold { int *busy; } Hold;

static int hold_end(lua_State *L)
{
  Hold *h = luaL_checkudata(L, 1, HOLD);
  if (h->busy) (*h->busy)--;
  h->busy = NULL;
  return 0;
}

static void hold(lua_State *L, int *busy)
{
  Hold *h = lua_newuserdatauv(L, sizeof *h, 0);
  h->busy = NULL;
  luaL_setmetatable(L, HOLD);
  lua_toclose(L, -1);
  (*busy)++;
  h->busy = busy;
}

static int busy_error(lua_State *L, const char *type)
{
  return luaL_error(L, "cannot close a %s while a call is using it", type);
}

/* ---- small helpers ---- */

/* Reads a {x, y, z} table at stack index i into v. */
static void read_vec3(lua_State *L, int i, const char *what, double v[3])
{
  if (!lua_istable(L, i)) luaL_error(L, "%s must be a table {x, y, z}, got %s", what, luaL_typename(L, i));
  for (int k = 0; k < 3; k++) {
    if (lua_geti(L, i, k + 1) != LUA_TNUMBER) luaL_error(L, "%s[%d] must be a number", what, k + 1);
    v[k] = lua_tonumber(L, -1);
    lua_pop(L, 1);
  }
}

static int opt_vec3(lua_State *L, int t, const char *key, double v[3])
{
  int present = lua_getfield(L, t, key) != LUA_TNIL;
  if (present) {
    char what[64];
    snprintf(what, sizeof what, "option '%s'", key);
    read_vec3(L, lua_gettop(L), what, v);
  }
  lua_pop(L, 1);
  return present;
}

static void push_vec3(lua_State *L, const double v[3])
{
  lua_createtable(L, 3, 0);
  for (int k = 0; k < 3; k++) {
    lua_pushnumber(L, v[k]);
    lua_rawseti(L, -2, k + 1);
  }
}

static void push_uvec3(lua_State *L, const uint32_t v[3])
{
  lua_createtable(L, 3, 0);
  for (int k = 0; k < 3; k++) {
    lua_pushinteger(L, v[k]);
    lua_rawseti(L, -2, k + 1);
  }
}

static void set_number(lua_State *L, const char *key, double v)
{
  lua_pushnumber(L, v);
  lua_setfield(L, -2, key);
}

/* ---- volumes ---- */

static int volume_close(lua_State *L)
{
  LVolume *v = tovolume(L, 1);
  if (v->busy) return busy_error(L, VOLUME);
  lc_reference_free(v->reference);
  lc_lod_cache_free(v->lod_cache);
  lc_brick_close(v->brick);
  v->reference = NULL;
  v->lod_cache = NULL;
  v->brick = NULL;
  return 0;
}

static int volume_dims(lua_State *L)
{
  push_uvec3(L, volume_header(L)->dims);
  return 1;
}

static int volume_grid(lua_State *L)
{
  push_uvec3(L, volume_header(L)->grid);
  return 1;
}

static int volume_spacing(lua_State *L)
{
  push_vec3(L, volume_header(L)->spacing);
  return 1;
}

/* World placement: bounds {{lo}, {hi}}, center, radius (of the sphere around
   the bounds), affine (rows), origin (voxel 0's centre), space. */
static int volume_bounds(lua_State *L)
{
  double lo[3], hi[3];
  lc_brick_world_bounds(volume_header(L), lo, hi);
  lua_createtable(L, 2, 0);
  push_vec3(L, lo);
  lua_rawseti(L, -2, 1);
  push_vec3(L, hi);
  lua_rawseti(L, -2, 2);
  return 1;
}

static int volume_center(lua_State *L)
{
  double c[3];
  lc_brick_world_centre(volume_header(L), c);
  push_vec3(L, c);
  return 1;
}

static int volume_radius(lua_State *L)
{
  double lo[3], hi[3], r2 = 0;
  lc_brick_world_bounds(volume_header(L), lo, hi);
  for (int a = 0; a < 3; a++) r2 += 0.25 * (hi[a] - lo[a]) * (hi[a] - lo[a]);
  lua_pushnumber(L, sqrt(r2));
  return 1;
}

static int volume_affine(lua_State *L)
{
  const lc_BrickHeader *h = volume_header(L);
  lua_createtable(L, 3, 0);
  for (int r = 0; r < 3; r++) {
    push_vec3(L, h->affine[r]);
    lua_rawseti(L, -2, r + 1);
  }
  return 1;
}

static int volume_origin(lua_State *L)
{
  push_vec3(L, volume_header(L)->origin);
  return 1;
}

static int volume_space(lua_State *L)
{
  lua_pushstring(L, lc_space_name(volume_header(L)->space));
  return 1;
}

static int volume_range(lua_State *L)
{
  const lc_BrickHeader *h = volume_header(L);
  lua_createtable(L, 2, 0);
  lua_pushnumber(L, h->value_min);
  lua_rawseti(L, -2, 1);
  lua_pushnumber(L, h->value_max);
  lua_rawseti(L, -2, 2);
  return 1;
}

static int volume_block(lua_State *L)
{
  lua_pushinteger(L, volume_header(L)->block);
  return 1;
}

static int volume_nlevels(lua_State *L)
{
  lua_pushinteger(L, volume_header(L)->levels);
  return 1;
}

static int volume_nblocks(lua_State *L)
{
  lua_pushinteger(L, volume_header(L)->nblocks);
  return 1;
}

static int volume_path(lua_State *L)
{
  lua_pushstring(L, lc_brick_path(checkvolume(L, 1)));
  return 1;
}

/* vol.units: "HU" for a CT in Hounsfield units, else "none" (lc_volume_units). */
static int volume_units(lua_State *L)
{
  lua_pushstring(L, lc_units_name(lc_volume_units(volume_header(L))));
  return 1;
}

/* The whole-volume histogram in `bins` bins (0: the file's; argument `arg`
   in messages), in a userdata whose __gc frees its arrays. */
static lc_Histogram *push_histogram(lua_State *L, lua_Integer bins, int arg)
{
  lc_Brick *b = checkvolume(L, 1);
  luaL_argcheck(L, bins >= 0 && bins <= LC_MAX_BINS, arg, "bins must be 1..256 (or absent: the file's own)");
  lc_Histogram *hist = lua_newuserdatauv(L, sizeof *hist, 0);
  memset(hist, 0, sizeof *hist);
  luaL_setmetatable(L, HISTOGRAM);
  lc_Err err = {0};
  if (lc_brick_volume_histogram(b, (uint32_t)bins, hist, &err) != LC_OK) {
    if (err.code == LC_E_USAGE) luaL_argerror(L, arg, err.msg);
    luaL_error(L, "%s", err.msg);
  }
  return hist;
}

static int histogram_gc(lua_State *L)
{
  lc_histogram_free(luaL_checkudata(L, 1, HISTOGRAM));
  return 0;
}

/* vol:histogram([bins]): the counts and the bins + 1 edges (input units) of
   the whole volume, from the file's block histograms. */
static int volume_histogram(lua_State *L)
{
  lc_Histogram *hist = push_histogram(L, luaL_optinteger(L, 2, 0), 2);
  lua_createtable(L, (int)hist->bins, 0);
  for (uint32_t i = 0; i < hist->bins; i++) {
    lua_pushinteger(L, (lua_Integer)hist->counts[i]);
    lua_rawseti(L, -2, (lua_Integer)i + 1);
  }
  lua_createtable(L, (int)hist->bins + 1, 0);
  for (uint32_t i = 0; i <= hist->bins; i++) {
    lua_pushnumber(L, hist->edges[i]);
    lua_rawseti(L, -2, (lua_Integer)i + 1);
  }
  return 2;
}

/* vol:percentile(p, ...): for each p (0..100) the value below which p percent
   of the voxels lie, from the whole-volume histogram. */
static int volume_percentile(lua_State *L)
{
  int n = lua_gettop(L) - 1;
  luaL_argcheck(L, n >= 1, 2, "percentile needs at least one p (0..100)");
  for (int i = 2; i <= n + 1; i++) {
    double p = luaL_checknumber(L, i);
    luaL_argcheck(L, p >= 0 && p <= 100, i, "a percentile is 0..100");
  }
  lc_Histogram *hist = push_histogram(L, 0, 1);
  for (int i = 2; i <= n + 1; i++) lua_pushnumber(L, lc_histogram_percentile(hist, lua_tonumber(L, i)));
  return n;
}

static int volume_tostring(lua_State *L)
{
  LVolume *v = tovolume(L, 1);
  if (!v->brick) lua_pushliteral(L, VOLUME " (closed)");
  else {
    const uint32_t *d = lc_brick_header(v->brick)->dims;
    lua_pushfstring(L, VOLUME " (%s, %dx%dx%d)", lc_brick_path(v->brick), (int)d[0], (int)d[1], (int)d[2]);
  }
  return 1;
}

static int l_open(lua_State *L)
{
  const char *path = luaL_checkstring(L, 1);
  LVolume *v = lua_newuserdatauv(L, sizeof *v, 0);
  *v = (LVolume){0};
  luaL_setmetatable(L, VOLUME);
  lc_Err err = {0};
  if (!(v->brick = lc_brick_open(path, &err))) return lc_lua_fail(L, err.code, &err);
  if (!(v->lod_cache = lc_lod_cache_new())) {
    lc_fail(&err, LC_E_NOMEM, "out of memory");
    return lc_lua_fail(L, err.code, &err);
  }
  return 1;
}

/* preprocess's range=: {lo, hi} (values) or a string as --range takes it
   ("0,1", "p0.1,p99.9"); absent, the whole range. Another type is an error. */
static int read_prep_range(lua_State *L, lc_PrepRange *out, lc_Err *err)
{
  int rc = LC_OK, t = lua_getfield(L, 1, "range");
  if (t == LUA_TSTRING) {
    rc = lc_prep_parse_range(lua_tostring(L, -1), out, err);
  } else if (t == LUA_TTABLE) {
    lua_geti(L, -1, 1);
    lua_geti(L, -2, 2);
    if (!lua_isnumber(L, -2) || !lua_isnumber(L, -1) || lua_rawlen(L, -3) != 2)
      return luaL_error(L, "preprocess: range must be {lo, hi} (numbers) or a string \"LO,HI\" / \"pA,pB\"");
    *out = (lc_PrepRange){.kind = LC_RANGE_VALUES, .lo = lua_tonumber(L, -2), .hi = lua_tonumber(L, -1)};
    lua_pop(L, 2);
  } else if (t != LUA_TNIL) {
    return luaL_error(L, "preprocess: range must be {lo, hi} or a string, not %s", lua_typename(L, t));
  }
  lua_pop(L, 1);
  return rc;
}

static int l_preprocess(lua_State *L)
{
  static const char *const options[] = {"input", "output", "block", "bins", "zstd", "threads", "quiet", "range", NULL};
  luaL_checktype(L, 1, LUA_TTABLE);
  lc_lua_check_options(L, 1, "preprocess", options, 0);
  const char *input = lc_lua_opt_string(L, 1, "input", NULL), *output = lc_lua_opt_string(L, 1, "output", NULL);
  if (!input || !output) return luaL_error(L, "preprocess needs input= and output=");
  lc_PrepOptions opt = lc_prep_defaults();
  opt.block = (uint32_t)lc_lua_opt_integer(L, 1, "block", opt.block, 1, INT32_MAX);
  opt.bins = (uint32_t)lc_lua_opt_integer(L, 1, "bins", opt.bins, 1, INT32_MAX);
  opt.zstd_level = (int)lc_lua_opt_integer(L, 1, "zstd", opt.zstd_level, INT32_MIN, INT32_MAX);
  opt.threads = (int)lc_lua_opt_integer(L, 1, "threads", opt.threads, 0, INT32_MAX);
  opt.progress = !lc_lua_opt_boolean(L, 1, "quiet", 0);
  lc_Err err = {0};
  if (read_prep_range(L, &opt.range, &err) != LC_OK || lc_prep_check_options(&opt, &err) != LC_OK)
    return luaL_error(L, "preprocess: %s", err.msg);
  lc_Source *src = lc_source_open(input, NULL, &err);
  if (!src) return lc_lua_fail(L, err.code, &err);
  int rc = lc_prep(src, output, &opt, NULL, &err);
  lc_source_close(src);
  if (rc != LC_OK) return lc_lua_fail(L, rc, &err);
  lua_pushboolean(L, 1);
  return 1;
}

/* ---- transfer functions ---- */

static int l_tf_new(lua_State *L)
{
  /* Called as lodcast.tf{...}: argument 1 is the lodcast.tf table itself. */
  lc_TF *tf = lua_newuserdatauv(L, sizeof *tf, 0);
  luaL_setmetatable(L, TF);
  lc_lua_read_tf(L, 2, "tf", tf);
  return 1;
}

/* lodcast.tf.preset(name [, vol | "HU" | "none"]): for a volume (its units
   and histogram), for data in those units, or without either (lc_tf_preset). */
static int l_tf_preset(lua_State *L)
{
  const char *name = luaL_checkstring(L, 1);
  lc_Units units = LC_UNITS_NONE;
  const LVolume *vol = luaL_testudata(L, 2, VOLUME);
  if (vol && !vol->brick) closed_error(L, VOLUME);
  if (!vol && !lua_isnoneornil(L, 2) && lc_units_parse(luaL_checkstring(L, 2), &units) != 0)
    return luaL_argerror(L, 2, "a lodcast.Volume or the units \"HU\" or \"none\"");
  lc_TF *tf = lua_newuserdatauv(L, sizeof *tf, 0);
  luaL_setmetatable(L, TF);
  lc_Err err = {0};
  int rc = vol ? lc_tf_preset_for(tf, name, vol->brick, &err)
               : lua_isnoneornil(L, 2) ? lc_tf_preset(tf, name, &err) : lc_tf_preset_in(tf, name, units, &err);
  if (rc != LC_OK) return luaL_argerror(L, 1, err.msg);
  return 1;
}

/* lodcast.tf.presets: the names as a list. */
static void push_preset_names(lua_State *L)
{
  lua_newtable(L);
  const char *s = lc_tf_preset_names();
  for (int i = 1; *s; i++) {
    size_t n = strcspn(s, ",");
    lua_pushlstring(L, s, n);
    lua_rawseti(L, -2, i);
    s += n;
    s += strspn(s, ", ");
  }
}

static int tf_points(lua_State *L)
{
  lc_TF *tf = totf(L, 1);
  lua_createtable(L, tf->npoints, 0);
  for (int i = 0; i < tf->npoints; i++) {
    lua_createtable(L, 5, 0);
    lua_pushnumber(L, tf->value[i]);
    lua_rawseti(L, -2, 1);
    for (int c = 0; c < 4; c++) {
      lua_pushnumber(L, tf->rgba[i][c]);
      lua_rawseti(L, -2, c + 2);
    }
    lua_rawseti(L, -2, i + 1);
  }
  return 1;
}

/* tf.raw: true when the points are in input units (raw = true). */
static int tf_raw(lua_State *L)
{
  lua_pushboolean(L, totf(L, 1)->units == LC_TF_INPUT);
  return 1;
}

/* tf.units: "input", "normalised" or "data" (the data's own units where it has any). */
static int tf_units(lua_State *L)
{
  static const char *const names[] = {"normalised", "input", "data"};
  lua_pushstring(L, names[totf(L, 1)->units]);
  return 1;
}

/* ---- cameras ---- */

/* Fills cam from the table at index t (the fields of lodcast.camera). */
static void camera_from_table(lua_State *L, int t, lc_Camera *cam)
{
  static const char *const options[] = {"eye", "target", "up", "fov", "ortho_height", NULL};
  lc_lua_check_options(L, t, "camera", options, 0);
  memset(cam, 0, sizeof *cam);
  if (!opt_vec3(L, t, "eye", cam->eye)) luaL_error(L, "camera needs eye = {x, y, z}");
  if (!opt_vec3(L, t, "target", cam->target)) luaL_error(L, "camera needs target = {x, y, z}");
  if (!opt_vec3(L, t, "up", cam->up)) cam->up[2] = 1;
  /* Present at all means orthographic, so a bad height is an error, not a silent perspective. */
  cam->ortho = lua_getfield(L, t, "ortho_height") != LUA_TNIL;
  int has_fov = lua_getfield(L, t, "fov") != LUA_TNIL;
  lua_pop(L, 2);
  if (cam->ortho && has_fov) luaL_error(L, "camera: set fov or ortho_height, not both");
  cam->ortho_height = lc_lua_opt_number(L, t, "ortho_height", 0);
  cam->fov = lc_lua_opt_number(L, t, "fov", 30);
  lc_Err err = {0};
  if (lc_camera_check(cam, &err) != LC_OK) luaL_error(L, "%s", err.msg);
}

static int l_camera(lua_State *L)
{
  /* Called as lodcast.camera{...}: argument 1 is the lodcast.camera table itself. */
  if (!lua_istable(L, 2)) luaL_error(L, "bad argument #1 to 'camera' (table expected, got %s)", luaL_typename(L, 2));
  lc_Camera *cam = lua_newuserdatauv(L, sizeof *cam, 0);
  memset(cam, 0, sizeof *cam);
  luaL_setmetatable(L, CAMERA);
  camera_from_table(L, 2, cam);
  return 1;
}

/* lodcast.camera.frame(vol [, {view=, fov=, ortho=, margin=, aspect=, box=}]). */
static int l_camera_frame(lua_State *L)
{
  static const char *const options[] = {"view", "fov", "ortho", "margin", "aspect", "box", NULL};
  const lc_BrickHeader *h = lc_brick_header(checkvolume(L, 1));
  if (lua_isnoneornil(L, 2)) lua_newtable(L);
  else luaL_checktype(L, 2, LUA_TTABLE);
  lc_lua_check_options(L, 2, "camera.frame", options, 0);
  lc_View view;
  const char *name = lc_lua_opt_string(L, 2, "view", "anterior");
  if (lc_view_parse(name, &view) != 0)
    luaL_error(L, "camera.frame: view '%s' is not one of %s", name, lc_view_names());
  lc_FrameOptions fo = lc_frame_defaults(view);
  fo.fov = lc_lua_opt_number(L, 2, "fov", fo.fov);
  fo.ortho = lc_lua_opt_boolean(L, 2, "ortho", 0);
  fo.margin = lc_lua_opt_number(L, 2, "margin", fo.margin);
  fo.aspect = lc_lua_opt_number(L, 2, "aspect", fo.aspect);
  if (lua_getfield(L, 2, "box") != LUA_TNIL) {
    const int box = lua_gettop(L);
    if (!lua_istable(L, box)) luaL_error(L, "option 'box' must be a table {{x0, y0, z0}, {x1, y1, z1}}");
    lua_geti(L, box, 1);
    read_vec3(L, lua_gettop(L), "option 'box'[1]", fo.box_lo);
    lua_geti(L, box, 2);
    read_vec3(L, lua_gettop(L), "option 'box'[2]", fo.box_hi);
    lua_pop(L, 2);
    fo.has_box = 1;
  }
  lua_pop(L, 1);
  lc_Camera *cam = lua_newuserdatauv(L, sizeof *cam, 0);
  memset(cam, 0, sizeof *cam);
  luaL_setmetatable(L, CAMERA);
  lc_Err err = {0};
  if (lc_camera_frame(h, &fo, cam, &err) != LC_OK) luaL_error(L, "camera.%s", err.msg);
  return 1;
}

static int camera_eye(lua_State *L)
{
  push_vec3(L, tocamera(L, 1)->eye);
  return 1;
}

static int camera_target(lua_State *L)
{
  push_vec3(L, tocamera(L, 1)->target);
  return 1;
}

static int camera_up(lua_State *L)
{
  push_vec3(L, tocamera(L, 1)->up);
  return 1;
}

/* fov of a perspective camera, ortho_height of an orthographic one; nil else. */
static int camera_fov(lua_State *L)
{
  lc_Camera *cam = tocamera(L, 1);
  if (cam->ortho) lua_pushnil(L);
  else lua_pushnumber(L, cam->fov);
  return 1;
}

static int camera_ortho_height(lua_State *L)
{
  lc_Camera *cam = tocamera(L, 1);
  if (cam->ortho) lua_pushnumber(L, cam->ortho_height);
  else lua_pushnil(L);
  return 1;
}

/* ---- render options ---- */

/* camera= and tf= (both required) of the table at t into opt. The TF userdata
   opt->tf points into is left on the stack, to stay there until the call returns. */
/* A camera given as a lodcast.camera or a plain table, at index i; `what`
   names it in the error otherwise. */
static void read_camera_at(lua_State *L, int i, lc_Camera *cam, const char *what)
{
  if (luaL_testudata(L, i, CAMERA)) *cam = *tocamera(L, i);
  else if (lua_istable(L, i)) camera_from_table(L, i, cam);
  else luaL_error(L, "%s must be a lodcast.camera or a table, got %s", what, luaL_typename(L, i));
}

/* The TF at index i (a lodcast.tf or a preset name) as it is for b, pushed as
   a new TF userdata (the caller's TF stays as it was, for any volume). */
static const lc_TF *push_tf_for(lua_State *L, int i, const lc_Brick *b)
{
  i = lua_absindex(L, i);
  lc_TF *tf = lua_newuserdatauv(L, sizeof *tf, 0);
  if (lua_type(L, i) == LUA_TSTRING) {
    lc_Err err = {0};
    if (lc_tf_preset_for(tf, lua_tostring(L, i), b, &err) != LC_OK) luaL_error(L, "%s", err.msg);
  } else if (luaL_testudata(L, i, TF)) {
    *tf = *(const lc_TF *)lua_touserdata(L, i);
    lc_tf_for_volume(tf, b);
  } else {
    luaL_error(L, "option 'tf' must be a lodcast.tf or a preset name, got %s", luaL_typename(L, i));
  }
  return tf;
}

static void read_view(lua_State *L, int t, const lc_Brick *b, lc_RenderOptions *opt)
{
  if (lua_getfield(L, t, "camera") == LUA_TNIL) luaL_error(L, "options need camera=");
  read_camera_at(L, lua_gettop(L), &opt->camera, "option 'camera'");
  lua_pop(L, 1);
  if (lua_getfield(L, t, "tf") == LUA_TNIL) luaL_error(L, "options need tf=");
  opt->tf = push_tf_for(L, -1, b);
  lua_remove(L, -2);
}

/* step=, ert=, tf_size=, background=: how samples are taken and composited. */
static void read_compositing(lua_State *L, int t, lc_RenderOptions *opt)
{
  opt->step = lc_lua_opt_number(L, t, "step", opt->step);
  opt->ert = lc_lua_opt_number(L, t, "ert", opt->ert);
  opt->tf_size = (uint32_t)lc_lua_opt_integer(L, t, "tf_size", opt->tf_size, 0, INT32_MAX);
  opt_vec3(L, t, "background", opt->background);
}

void lc_lua_read_shading(lua_State *L, int t, const char *what, lc_Shading *out)
{
  static const char *const fields[] = {"ambient", "diffuse", "specular", "shininess", NULL};
  t = lua_absindex(L, t);
  int type = lua_getfield(L, t, "shading");
  if (type == LUA_TBOOLEAN) {
    *out = lc_shading_defaults();
    out->on = lua_toboolean(L, -1);
  } else if (type == LUA_TTABLE) {
    int s = lua_gettop(L);
    char name[96];
    snprintf(name, sizeof name, "%s: shading", what);
    lc_lua_check_options(L, s, name, fields, 0);
    *out = lc_shading_defaults();
    out->ambient = lc_lua_opt_number(L, s, "ambient", out->ambient);
    out->diffuse = lc_lua_opt_number(L, s, "diffuse", out->diffuse);
    out->specular = lc_lua_opt_number(L, s, "specular", out->specular);
    out->shininess = lc_lua_opt_number(L, s, "shininess", out->shininess);
  } else if (type != LUA_TNIL) {
    luaL_error(L, "%s: option 'shading' must be a table {ambient=, diffuse=, specular=, shininess=} or a boolean, "
               "got %s", what, luaL_typename(L, -1));
  }
  lua_pop(L, 1);
}

void lc_lua_read_gradient_opacity(lua_State *L, int t, const char *what, lc_GradientOpacity *out)
{
  t = lua_absindex(L, t);
  int type = lua_getfield(L, t, "gradient_opacity");
  if (type == LUA_TBOOLEAN && !lua_toboolean(L, -1)) {
    out->on = 0;
  } else if (type != LUA_TNIL) {
    double v[2];
    for (int k = 0; k < 2; k++) {
      if (type != LUA_TTABLE || luaL_len(L, -1) != 2 || lua_geti(L, -1, k + 1) != LUA_TNUMBER)
        luaL_error(L, "%s: option 'gradient_opacity' must be {lo, hi} (data units per mm) or false", what);
      v[k] = lua_tonumber(L, -1);
      lua_pop(L, 1);
    }
    *out = (lc_GradientOpacity){.on = 1, .lo = v[0], .hi = v[1]};
  }
  lua_pop(L, 1);
}

/* shading=, gradient_opacity=, jitter=, preintegrate=: lighting, opacity by
   gradient, first-sample offsets, pre-integrated segments. */
static void read_look(lua_State *L, int t, const char *what, lc_RenderOptions *opt)
{
  lc_lua_read_shading(L, t, what, &opt->shading);
  lc_lua_read_gradient_opacity(L, t, what, &opt->gradient_opacity);
  opt->jitter = lc_lua_opt_boolean(L, t, "jitter", 0);
  opt->preintegrate = lc_lua_opt_boolean(L, t, "preintegrate", 0);
}

/* width= and height= for the calls that have no renderer. */
static void read_size(lua_State *L, int t, lc_RenderOptions *opt)
{
  opt->width = (uint32_t)lc_lua_opt_integer(L, t, "width", 512, 1, LC_MAX_IMAGE_SIDE);
  opt->height = (uint32_t)lc_lua_opt_integer(L, t, "height", 512, 1, LC_MAX_IMAGE_SIDE);
}

/* opts.levels: one entry per block in row-major order, a level or false for a
   culled block. Leaves the buffer opt->levels points into on the stack. */
static void read_level_list(lua_State *L, int t, const lc_BrickHeader *h, lc_RenderOptions *opt)
{
  if (lua_getfield(L, t, "levels") != LUA_TTABLE)
    luaL_error(L, "option 'levels' must be a table with one level per block, got %s", luaL_typename(L, -1));
  int lt = lua_gettop(L);
  lua_Integer n = luaL_len(L, lt);
  if (n != (lua_Integer)h->nblocks)
    luaL_error(L, "option 'levels' must have one level per block: the volume has %d blocks, the list %I entries",
               (int)h->nblocks, n);
  uint8_t *levels = lua_newuserdatauv(L, h->nblocks, 0);
  for (uint32_t i = 0; i < h->nblocks; i++) {
    int type = lua_geti(L, lt, (lua_Integer)i + 1), isint = 0;
    lua_Integer l = type == LUA_TNUMBER ? lua_tointegerx(L, -1, &isint) : -1;
    if (type == LUA_TBOOLEAN && !lua_toboolean(L, -1)) levels[i] = LC_LEVEL_CULLED;
    else if (isint && l >= 0 && l < (lua_Integer)h->levels) levels[i] = (uint8_t)l;
    else
      luaL_error(L, "option 'levels': block %d has level %s (levels are 0..%d, or false to cull)", (int)i + 1,
                 luaL_tolstring(L, -1, NULL), (int)h->levels - 1);
    lua_pop(L, 1);
  }
  lua_remove(L, lt);
  opt->levels = levels;
}


/* opts.prefetch: the cameras of the frames to come (a list, or a function
   returning one), each given the frame's own lod options; their selections are
   read ahead at a lower priority. Leaves the selections' buffers on the stack. */
static void apply_prefetch(lua_State *L, int t, const LVolume *v, lc_LodOptions lo, lc_RenderOptions *opt)
{
  int type = lua_getfield(L, t, "prefetch");
  if (type == LUA_TFUNCTION) {
    lua_call(L, 0, 1);
    type = lua_type(L, -1);
  }
  if (type == LUA_TNIL) {
    lua_pop(L, 1);
    return;
  }
  if (type != LUA_TTABLE) luaL_error(L, "option 'prefetch' must be a list of cameras or a function returning one");
  int list = lua_gettop(L);
  lua_Integer n = luaL_len(L, list);
  luaL_argcheck(L, n <= 64, 3, "option 'prefetch' takes at most 64 cameras");
  lc_Prefetch *ahead = lua_newuserdatauv(L, sizeof *ahead * (size_t)(n ? n : 1), 0);
  for (lua_Integer k = 1; k <= n; k++) {
    lua_geti(L, list, k);
    read_camera_at(L, lua_gettop(L), &lo.camera, "a prefetch camera");
    lua_pop(L, 1);
    lc_Selection sel;
    lc_lua_lod_select(L, v->lod_cache, v->brick, &lo, &sel);
    ahead[k - 1] = (lc_Prefetch){.levels = sel.levels, .camera = lo.camera};
  }
  opt->prefetch = ahead;
  opt->nprefetch = (uint32_t)n;
}

/* Runs the selection that opts.lod (at index t) asks for and points opt->levels
   at it, and those of opts.prefetch; leaves their buffers and then its stats on
   the stack. */
static void apply_lod(lua_State *L, int t, const LVolume *v, lc_RenderOptions *opt)
{
  const lc_Brick *b = v->brick;
  static const char *const options[] = {"policy", "threshold", "level", "budget", "budget_mb", NULL};
  if (lua_getfield(L, t, "lod") != LUA_TTABLE)
    luaL_error(L, "option 'lod' must be a table of lod options, got %s", luaL_typename(L, -1));
  int lt = lua_gettop(L);
  lc_lua_check_options(L, lt, "lod", options, 0);
  lc_LodOptions lo = {.tf = opt->tf, .camera = opt->camera, .width = opt->width, .height = opt->height};
  lc_lua_lod_options(L, lt, b, &lo);
  lc_Selection sel;
  lc_lua_lod_select(L, v->lod_cache, b, &lo, &sel);
  opt->levels = sel.levels;
  opt->atlas_mb = lo.budget_mb;
  apply_prefetch(L, t, v, lo, opt);
  lc_lua_push_lod_stats(L, &sel, (int)lc_brick_header(b)->levels);
}

/* sampling= and one of level=, levels=, lod=: which data render samples.
   Returns 1 when lod= left the selection's stats on top of the stack. */
static int read_levels(lua_State *L, int t, const LVolume *v, lc_RenderOptions *opt)
{
  const lc_Brick *b = v->brick;
  const lc_BrickHeader *h = lc_brick_header(b);
  const char *sampling = lc_lua_opt_string(L, t, "sampling", "ii");
  if (strcmp(sampling, "ii") != 0 && strcmp(sampling, "nb") != 0)
    luaL_error(L, "option 'sampling' must be \"nb\" or \"ii\", got \"%s\"", sampling);
  opt->sampling = sampling[0] == 'i' ? LC_II : LC_NB;
  opt->adaptive = lc_lua_opt_boolean(L, t, "adaptive", 0);
  /* at most one of them, so none is silently ignored */
  static const char *const choices[] = {"level", "levels", "lod"};
  int given[3], count = 0;
  for (int i = 0; i < 3; i++) {
    given[i] = lua_getfield(L, t, choices[i]) != LUA_TNIL;
    count += given[i];
    lua_pop(L, 1);
  }
  if (count > 1) luaL_error(L, "render: set one of level, levels and lod, not several");
  int has_prefetch = lua_getfield(L, t, "prefetch") != LUA_TNIL;
  lua_pop(L, 1);
  if (has_prefetch && !given[2]) luaL_error(L, "render: prefetch needs lod= (the coming frames' selections use it)");
  opt->level = (int)lc_lua_opt_integer(L, t, "level", 0, 0, (lua_Integer)h->levels - 1);
  if (given[1]) read_level_list(L, t, h, opt);
  if (given[2]) apply_lod(L, t, v, opt);
  return given[2];
}

/* ---- images ---- */

static LImage *push_image(lua_State *L)
{
  LImage *im = lua_newuserdatauv(L, sizeof *im, 1);
  im->image = NULL;
  luaL_setmetatable(L, IMAGE);
  return im;
}

static int image_close(lua_State *L)
{
  LImage *im = toimage(L, 1);
  lc_image_free(im->image);
  im->image = NULL;
  return 0;
}

static void set_integer(lua_State *L, const char *key, uint64_t v)
{
  lua_pushinteger(L, (lua_Integer)v);
  lua_setfield(L, -2, key);
}

static void set_boolean(lua_State *L, const char *key, int v)
{
  lua_pushboolean(L, v);
  lua_setfield(L, -2, key);
}

/* Pushes img.stats.stream: what the frame read, found cached, uploaded and waited for. */
static void push_stream_stats(lua_State *L, const lc_StreamFrameStats *s)
{
  lua_newtable(L);
  set_integer(L, "bytes_read", s->bytes_read);
  set_integer(L, "cache_hits", s->cache_hits);
  set_integer(L, "cache_misses", s->cache_misses);
  set_integer(L, "blocks_uploaded", s->blocks_uploaded);
  set_integer(L, "upload_writes", s->upload_writes);
  set_integer(L, "bytes_uploaded", s->bytes_uploaded);
  set_integer(L, "table_writes", s->table_writes);
  set_integer(L, "cache_bytes", s->cache_bytes);
  set_number(L, "ms_wait_io", s->ms_wait_io);
  set_number(L, "atlas_fill", s->atlas_fill);
  set_number(L, "atlas_fragmentation", s->atlas_fragmentation);
  set_integer(L, "bricks_moved", s->bricks_moved);
  set_integer(L, "bytes_moved", s->bytes_moved);
  set_number(L, "wanted_fraction", s->wanted_fraction);
}

/* Stores the frame's stats as the image's user value. */
static void attach_stats(lua_State *L, const lc_RenderStats *st, const lc_Brick *b)
{
  lua_newtable(L);
  lua_newtable(L);
  set_number(L, "select", st->ms_select);
  set_number(L, "upload", st->ms_upload);
  set_number(L, "render", st->ms_render);
  set_number(L, "readback", st->ms_readback);
  set_number(L, "total", st->ms_total);
  lua_setfield(L, -2, "ms");
  set_integer(L, "samples", st->samples);
  set_integer(L, "samples_blended", st->samples_blended);
  set_integer(L, "rays_in_volume", st->rays_in_volume);
  set_integer(L, "rays_capped", st->rays_capped);
  set_integer(L, "atlas_bytes", st->atlas_bytes);
  set_boolean(L, "atlas_reused", st->atlas_reused);
  set_boolean(L, "tf_reused", st->tf_reused);
  set_boolean(L, "atlas_rebuilt", st->atlas_rebuilt);
  set_boolean(L, "atlas_compacted", st->atlas_compacted);
  push_stream_stats(L, &st->stream);
  lua_setfield(L, -2, "stream");
  set_integer(L, "culled", st->culled);
  lc_lua_push_level_counts(L, st->blocks_per_level, (int)lc_brick_header(b)->levels);
  lua_setfield(L, -2, "blocks_per_level");
  lua_setiuservalue(L, -2, 1);
}

static int image_width(lua_State *L)
{
  lua_pushinteger(L, checkimage(L, 1)->width);
  return 1;
}

static int image_height(lua_State *L)
{
  lua_pushinteger(L, checkimage(L, 1)->height);
  return 1;
}

static int image_stats(lua_State *L)
{
  checkimage(L, 1);
  lua_getiuservalue(L, 1, 1);
  return 1;
}

static int image_tostring(lua_State *L)
{
  LImage *im = toimage(L, 1);
  if (!im->image) lua_pushliteral(L, IMAGE " (closed)");
  else lua_pushfstring(L, IMAGE " (%dx%d)", (int)im->image->width, (int)im->image->height);
  return 1;
}

static int image_save(lua_State *L)
{
  lc_Image *img = checkimage(L, 1);
  const char *path = luaL_checkstring(L, 2);
  lc_Err err = {0};
  int rc = lc_image_save_png(img, path, &err);
  if (rc != LC_OK) return lc_lua_fail(L, rc, &err);
  lua_pushboolean(L, 1);
  return 1;
}

static void read_color(lua_State *L, int i, uint8_t rgba[4])
{
  double c[3] = {0, 0, 0};
  if (!lua_isnoneornil(L, i)) read_vec3(L, i, "color", c);
  for (int k = 0; k < 3; k++) rgba[k] = (uint8_t)lround(255.0 * fmin(1.0, fmax(0.0, c[k])));
  rgba[3] = 255;
}

static int image_blit(lua_State *L)
{
  lc_Image *dst = checkimage(L, 1), *src = checkimage(L, 2);
  luaL_argcheck(L, src != dst, 2, "cannot blit an image onto itself");
  lc_image_blit(dst, src, (int)luaL_checkinteger(L, 3), (int)luaL_checkinteger(L, 4));
  return 0;
}

/* The drawing calls read their colour table (whose __index could close the
   image) before they take the image's pixels. */
static int image_text(lua_State *L)
{
  toimage(L, 1);
  int x = (int)luaL_checkinteger(L, 2), y = (int)luaL_checkinteger(L, 3);
  const char *text = luaL_checkstring(L, 4);
  int scale = (int)luaL_optinteger(L, 5, 1);
  luaL_argcheck(L, scale >= 1 && scale <= 16, 5, "scale must be 1..16");
  uint8_t rgba[4];
  read_color(L, 6, rgba);
  if (lua_isnoneornil(L, 6)) rgba[0] = rgba[1] = rgba[2] = 255;
  lua_pushinteger(L, lc_image_draw_text(checkimage(L, 1), x, y, text, scale, rgba));
  return 1;
}

/* img:fill(x, y, w, h, {r,g,b}): a filled rectangle, clipped to the image. */
static int image_fill(lua_State *L)
{
  toimage(L, 1);
  lua_Integer x = luaL_checkinteger(L, 2), y = luaL_checkinteger(L, 3);
  lua_Integer w = luaL_checkinteger(L, 4), h = luaL_checkinteger(L, 5);
  luaL_argcheck(L, x >= INT32_MIN && x <= INT32_MAX, 2, "x out of range");
  luaL_argcheck(L, y >= INT32_MIN && y <= INT32_MAX, 3, "y out of range");
  luaL_argcheck(L, w >= 0 && w <= INT32_MAX, 4, "width must be 0..2^31-1");
  luaL_argcheck(L, h >= 0 && h <= INT32_MAX, 5, "height must be 0..2^31-1");
  luaL_checktype(L, 6, LUA_TTABLE);
  uint8_t rgba[4];
  read_color(L, 6, rgba);
  lc_image_fill_rect(checkimage(L, 1), (int)x, (int)y, (int)w, (int)h, rgba);
  return 0;
}

/* img:line(x0, y0, x1, y1, {r,g,b}): a one-pixel line, both ends included, clipped. */
static int image_line(lua_State *L)
{
  toimage(L, 1);
  int c[4];
  for (int i = 0; i < 4; i++) {
    lua_Integer v = luaL_checkinteger(L, i + 2);
    luaL_argcheck(L, v >= INT32_MIN && v <= INT32_MAX, i + 2, "coordinate out of range");
    c[i] = (int)v;
  }
  luaL_checktype(L, 6, LUA_TTABLE);
  uint8_t rgba[4];
  read_color(L, 6, rgba);
  lc_image_draw_line(checkimage(L, 1), c[0], c[1], c[2], c[3], rgba);
  return 0;
}

static int image_pixel(lua_State *L)
{
  lc_Image *img = checkimage(L, 1);
  lua_Integer x = luaL_checkinteger(L, 2), y = luaL_checkinteger(L, 3);
  luaL_argcheck(L, x >= 0 && x < img->width, 2, "x outside the image");
  luaL_argcheck(L, y >= 0 && y < img->height, 3, "y outside the image");
  const uint8_t *p = img->rgba + ((size_t)y * img->width + (size_t)x) * 4;
  for (int c = 0; c < 4; c++) lua_pushinteger(L, p[c]);
  return 4;
}

static int l_image_new(lua_State *L)
{
  lua_Integer w = luaL_checkinteger(L, 1), h = luaL_checkinteger(L, 2);
  luaL_argcheck(L, w >= 1 && w <= LC_MAX_IMAGE_SIDE, 1, "width must be 1..8192");
  luaL_argcheck(L, h >= 1 && h <= LC_MAX_IMAGE_SIDE, 2, "height must be 1..8192");
  uint8_t rgba[4];
  read_color(L, 3, rgba);
  LImage *im = push_image(L);
  lc_Err err = {0};
  if (!(im->image = lc_image_new((uint32_t)w, (uint32_t)h, &err))) return luaL_error(L, "%s", err.msg);
  lc_image_fill_rect(im->image, 0, 0, (int)w, (int)h, rgba);
  return 1;
}

static int l_image_load(lua_State *L)
{
  const char *path = luaL_checkstring(L, 1);
  LImage *im = push_image(L);
  lc_Err err = {0};
  if (!(im->image = lc_image_load_png(path, &err))) return lc_lua_fail(L, err.code, &err);
  return 1;
}

static int l_diff(lua_State *L)
{
  lc_Image *a = checkimage(L, 1), *b = checkimage(L, 2);
  lc_DiffStats d;
  lc_Err err = {0};
  if (lc_image_diff(a, b, &d, NULL, &err) != LC_OK) return luaL_error(L, "diff: %s", err.msg);
  lua_newtable(L);
  const char *names[2] = {"de76", "de2000"};
  const double vals[2][3] = {{d.de76_mean, d.de76_p99, d.de76_max}, {d.de2000_mean, d.de2000_p99, d.de2000_max}};
  for (int m = 0; m < 2; m++) {
    lua_newtable(L);
    set_number(L, "mean", vals[m][0]);
    set_number(L, "p99", vals[m][1]);
    set_number(L, "max", vals[m][2]);
    lua_setfield(L, -2, names[m]);
  }
  set_number(L, "rmse", d.rmse);
  set_number(L, "psnr", d.psnr);
  return 1;
}

/* ---- renderers ---- */

static int renderer_close(lua_State *L)
{
  LRenderer *r = torenderer(L, 1);
  if (r->busy) return busy_error(L, RENDERER);
  lc_renderer_free(r->renderer);
  r->renderer = NULL;
  return 0;
}

/* mode= "complete" or "progressive" (lc_RenderMode), fallback when absent. */
static lc_RenderMode read_mode(lua_State *L, int t, lc_RenderMode fallback)
{
  const char *mode = lc_lua_opt_string(L, t, "mode", NULL);
  if (!mode) return fallback;
  if (strcmp(mode, "complete") != 0 && strcmp(mode, "progressive") != 0)
    luaL_error(L, "option 'mode' must be \"complete\" or \"progressive\", got \"%s\"", mode);
  return mode[0] == 'p' ? LC_PROGRESSIVE : LC_COMPLETE;
}

static int l_renderer(lua_State *L)
{
  static const char *const options[] = {"width", "height", "device", "verbose", "cache_mb", "io_threads", "mode",
                                        NULL};
  if (lua_isnoneornil(L, 1)) {
    lua_settop(L, 0);
    lua_newtable(L);
  }
  luaL_checktype(L, 1, LUA_TTABLE);
  lc_lua_check_options(L, 1, "renderer", options, 0);
  lua_Integer w = lc_lua_opt_integer(L, 1, "width", 512, 1, LC_MAX_IMAGE_SIDE);
  lua_Integer h = lc_lua_opt_integer(L, 1, "height", 512, 1, LC_MAX_IMAGE_SIDE);
  const char *device = lc_lua_opt_string(L, 1, "device", NULL);
  int verbose = lc_lua_opt_boolean(L, 1, "verbose", 0);
  double cache_mb = lc_lua_opt_number(L, 1, "cache_mb", LC_DEFAULT_CACHE_MB);
  luaL_argcheck(L, cache_mb > 0, 1, "option 'cache_mb' must be positive");
  int io_threads = (int)lc_lua_opt_integer(L, 1, "io_threads", 0, 0, 256);
  lc_RenderMode mode = read_mode(L, 1, LC_COMPLETE);
  LRenderer *r = lua_newuserdatauv(L, sizeof *r, 0);
  *r = (LRenderer){.width = (uint32_t)w, .height = (uint32_t)h, .mode = mode};
  luaL_setmetatable(L, RENDERER);
  lc_Err err = {0};
  lc_RendererConfig cfg;
  char kernels[4200];
  if (lc_frontend_renderer_config(device, verbose, kernels, sizeof kernels, &cfg, &err) != LC_OK)
    return lc_lua_fail(L, LC_E_IO, &err);
  cfg.cache_mb = cache_mb;
  cfg.io_threads = io_threads;
  if (!(r->renderer = lc_renderer_new(&cfg, &err))) return lc_lua_fail(L, err.code, &err);
  return 1;
}

static int renderer_render(lua_State *L)
{
  static const char *const options[] = {"camera", "tf", "step", "ert", "tf_size", "background", "sampling",
                                        "adaptive", "level", "levels", "lod", "mode", "prefetch", "shading",
                                        "gradient_opacity", "jitter", "preintegrate", NULL};
  LRenderer *r = checkrenderer(L, 1);
  lc_Brick *b = checkvolume(L, 2);
  luaL_checktype(L, 3, LUA_TTABLE);
  lua_settop(L, 3);
  hold(L, &r->busy);
  hold(L, &tovolume(L, 2)->busy);
  lc_lua_check_options(L, 3, "render", options, 0);
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = r->width;
  opt.height = r->height;
  opt.mode = read_mode(L, 3, r->mode);
  /* shown only for a frame over a second, on a terminal, unless quiet or under a batch's bar */
  opt.progress = !lc_lua_frame_progress_off(L);
  read_view(L, 3, b, &opt);
  read_compositing(L, 3, &opt);
  read_look(L, 3, "render", &opt);
  int lod_stats = read_levels(L, 3, tovolume(L, 2), &opt) ? lua_gettop(L) : 0;
  lc_Err err = {0};
  lc_RenderStats st;
  LImage *im = push_image(L);
  int rc = lc_render(r->renderer, b, &opt, &im->image, &st, &err);
  if (rc == LC_E_USAGE || rc == LC_E_RANGE) return luaL_error(L, "render: %s", err.msg);
  if (rc != LC_OK) return lc_lua_fail(L, rc, &err);
  attach_stats(L, &st, b);
  if (lod_stats) {
    lua_getiuservalue(L, -1, 1);
    lua_pushvalue(L, lod_stats);
    lua_setfield(L, -2, "lod");
    lua_pop(L, 1);
  }
  return 1;
}

static int renderer_device(lua_State *L)
{
  lua_pushstring(L, lc_renderer_device(checkrenderer(L, 1)->renderer));
  return 1;
}

static int renderer_width(lua_State *L)
{
  lua_pushinteger(L, checkrenderer(L, 1)->width);
  return 1;
}

static int renderer_height(lua_State *L)
{
  lua_pushinteger(L, checkrenderer(L, 1)->height);
  return 1;
}

static int renderer_tostring(lua_State *L)
{
  LRenderer *r = torenderer(L, 1);
  if (!r->renderer) lua_pushliteral(L, RENDERER " (closed)");
  else lua_pushfstring(L, RENDERER " (%s, %dx%d)", lc_renderer_device(r->renderer), (int)r->width, (int)r->height);
  return 1;
}

static int l_reference(lua_State *L)
{
  static const char *const options[] = {"camera", "tf", "step", "ert", "tf_size", "background",
                                        "width", "height", "shading", "gradient_opacity", "jitter", "preintegrate",
                                        NULL};
  LVolume *v = tovolume(L, 1);
  lc_Brick *b = checkvolume(L, 1);
  luaL_checktype(L, 2, LUA_TTABLE);
  lua_settop(L, 2);
  hold(L, &v->busy);
  lc_lua_check_options(L, 2, "reference", options, 0);
  lc_RenderOptions opt = lc_render_defaults();
  read_size(L, 2, &opt);
  read_view(L, 2, b, &opt);
  read_compositing(L, 2, &opt);
  read_look(L, 2, "reference", &opt);
  lc_Err err = {0};
  if (!v->reference && !(v->reference = lc_reference_new(b, &err))) return lc_lua_fail(L, err.code, &err);
  lc_RenderStats st;
  LImage *im = push_image(L);
  int rc = lc_reference_render(v->reference, &opt, &im->image, &st, &err);
  if (rc == LC_E_USAGE || rc == LC_E_RANGE) return luaL_error(L, "reference: %s", err.msg);
  if (rc != LC_OK) return lc_lua_fail(L, rc, &err);
  attach_stats(L, &st, b);
  return 1;
}

/* lodcast.tfplot(vol, tf [, {width=, height=, bins=, range = {lo, hi}, title=}]):
   an image of tf over the volume's histogram (lc_tf_plot). */
static int l_tfplot(lua_State *L)
{
  static const char *const options[] = {"width", "height", "bins", "range", "title", NULL};
  lc_Brick *b = checkvolume(L, 1);
  lua_settop(L, 3);
  if (lua_isnil(L, 3)) {
    lua_newtable(L);
    lua_replace(L, 3);
  }
  luaL_checktype(L, 3, LUA_TTABLE);
  hold(L, &tovolume(L, 1)->busy);
  lc_lua_check_options(L, 3, "tfplot", options, 0);
  lc_TfPlotOptions opt = lc_tf_plot_defaults();
  opt.width = (uint32_t)lc_lua_opt_integer(L, 3, "width", opt.width, 1, LC_MAX_IMAGE_SIDE);
  opt.height = (uint32_t)lc_lua_opt_integer(L, 3, "height", opt.height, 1, LC_MAX_IMAGE_SIDE);
  opt.bins = (uint32_t)lc_lua_opt_integer(L, 3, "bins", 0, 0, LC_MAX_BINS);
  opt.title = lc_lua_opt_string(L, 3, "title", NULL);
  if (lua_getfield(L, 3, "range") != LUA_TNIL) {
    double range[2];
    if (!lua_istable(L, -1) || lua_rawlen(L, -1) != 2 || lua_geti(L, -1, 1) != LUA_TNUMBER ||
        lua_geti(L, -2, 2) != LUA_TNUMBER)
      return luaL_error(L, "tfplot: range must be {lo, hi} (numbers)");
    range[0] = lua_tonumber(L, -2), range[1] = lua_tonumber(L, -1);
    lua_pop(L, 2);
    opt.has_range = 1, opt.lo = range[0], opt.hi = range[1];
  }
  lua_pop(L, 1);
  const lc_TF *tf = push_tf_for(L, 2, b);
  LImage *im = push_image(L);
  lc_Err err = {0};
  if (!(im->image = lc_tf_plot(b, tf, &opt, &err))) {
    if (err.code == LC_E_NOMEM) return lc_lua_fail(L, err.code, &err);
    return luaL_error(L, "tfplot: %s", err.msg);
  }
  return 1;
}

/* lodcast.select(vol, {camera=, tf=, width=, height=, policy=, threshold=,
   level=, budget= or budget_mb=}): the selection's stats, with `levels` the list of each
   block's level (false when culled). */
static int l_select(lua_State *L)
{
  static const char *const options[] = {"camera", "tf", "width", "height", "policy", "threshold", "level",
                                        "budget", "budget_mb", NULL};
  lc_Brick *b = checkvolume(L, 1);
  luaL_checktype(L, 2, LUA_TTABLE);
  lua_settop(L, 2);
  hold(L, &tovolume(L, 1)->busy);
  lc_lua_check_options(L, 2, "select", options, 0);
  lc_RenderOptions ro = lc_render_defaults();
  read_size(L, 2, &ro);
  read_view(L, 2, b, &ro);
  lc_LodOptions lo = {.tf = ro.tf, .camera = ro.camera, .width = ro.width, .height = ro.height};
  lc_lua_lod_options(L, 2, b, &lo);
  lc_Selection sel;
  lc_lua_lod_select(L, tovolume(L, 1)->lod_cache, b, &lo, &sel);
  lc_lua_push_lod_stats(L, &sel, (int)lc_brick_header(b)->levels);
  lua_createtable(L, (int)sel.nblocks, 0);
  for (uint32_t i = 0; i < sel.nblocks; i++) {
    if (sel.levels[i] == LC_LEVEL_CULLED) lua_pushboolean(L, 0);
    else lua_pushinteger(L, sel.levels[i]);
    lua_rawseti(L, -2, (lua_Integer)i + 1);
  }
  lua_setfield(L, -2, "levels");
  return 1;
}

/* ---- module ---- */

static void new_types(lua_State *L)
{
  static const luaL_Reg none[] = {{NULL, NULL}};
  static const luaL_Reg volume_meta[] = {{"__gc", volume_close}, {"__close", volume_close},
                                         {"__tostring", volume_tostring}, {NULL, NULL}};
  static const luaL_Reg volume_methods[] = {{"close", volume_close}, {"histogram", volume_histogram},
                                            {"percentile", volume_percentile}, {NULL, NULL}};
  static const luaL_Reg volume_properties[] = {{"dims", volume_dims}, {"grid", volume_grid},
                                               {"spacing", volume_spacing}, {"range", volume_range},
                                               {"block", volume_block}, {"nlevels", volume_nlevels},
                                               {"nblocks", volume_nblocks}, {"path", volume_path},
                                               {"units", volume_units},
                                               {"bounds", volume_bounds}, {"center", volume_center},
                                               {"radius", volume_radius}, {"affine", volume_affine},
                                               {"origin", volume_origin}, {"space", volume_space}, {NULL, NULL}};
  static const luaL_Reg renderer_meta[] = {{"__gc", renderer_close}, {"__close", renderer_close},
                                           {"__tostring", renderer_tostring}, {NULL, NULL}};
  static const luaL_Reg renderer_methods[] = {{"render", renderer_render}, {"close", renderer_close}, {NULL, NULL}};
  static const luaL_Reg renderer_properties[] = {{"device", renderer_device}, {"width", renderer_width},
                                                 {"height", renderer_height}, {NULL, NULL}};
  static const luaL_Reg image_meta[] = {{"__gc", image_close}, {"__close", image_close},
                                        {"__tostring", image_tostring}, {NULL, NULL}};
  static const luaL_Reg image_methods[] = {{"save", image_save}, {"pixel", image_pixel}, {"blit", image_blit},
                                           {"text", image_text}, {"fill", image_fill}, {"line", image_line},
                                           {"close", image_close}, {NULL, NULL}};
  static const luaL_Reg image_properties[] = {{"width", image_width}, {"height", image_height},
                                              {"stats", image_stats}, {NULL, NULL}};
  static const luaL_Reg camera_properties[] = {{"eye", camera_eye}, {"target", camera_target}, {"up", camera_up},
                                               {"fov", camera_fov}, {"ortho_height", camera_ortho_height},
                                               {NULL, NULL}};
  lc_lua_new_type(L, VOLUME, volume_meta, volume_methods, volume_properties);
  lc_lua_new_type(L, RENDERER, renderer_meta, renderer_methods, renderer_properties);
  lc_lua_new_type(L, IMAGE, image_meta, image_methods, image_properties);
  lc_lua_new_type(L, CAMERA, none, none, camera_properties);
  luaL_newmetatable(L, HOLD);
  lua_pushcfunction(L, hold_end);
  lua_setfield(L, -2, "__close");
  lua_pop(L, 1);
  luaL_newmetatable(L, HISTOGRAM);
  lua_pushcfunction(L, histogram_gc);
  lua_setfield(L, -2, "__gc");
  lua_pop(L, 1);
}

/* Runs lua/lodcast/NAME.lua of the data folder (text only) with one result. */
static void run_library_file(lua_State *L, const char *name)
{
  char dir[4096];
  if (lc_data_dir(dir, sizeof dir) != 0)
    luaL_error(L, "lodcast.tf's helpers need the Lua library (lua/lodcast/%s.lua): set LODCAST_DATA", name);
  lua_pushfstring(L, "%s/lua/lodcast/%s.lua", dir, name);
  if (luaL_loadfilex(L, lua_tostring(L, -1), "t") != LUA_OK) lua_error(L);
  lua_remove(L, -2);
  lua_call(L, 0, 1);
}

/* __index of lodcast.tf: the first key it lacks loads its Lua helpers
   (tf_helpers.lua, given the table and colormaps.lua's maps) into it. */
static int tf_table_index(lua_State *L)
{
  if (lua_getfield(L, LUA_REGISTRYINDEX, "lodcast.tf_helpers") == LUA_TNIL) {
    run_library_file(L, "tf_helpers");
    lua_pushvalue(L, 1);
    run_library_file(L, "colormaps");
    lua_call(L, 2, 0);
    lua_pushboolean(L, 1); /* loaded: only after it worked, so a failure says so again */
    lua_setfield(L, LUA_REGISTRYINDEX, "lodcast.tf_helpers");
  }
  lua_settop(L, 2);
  lua_rawget(L, 1);
  return 1;
}

void lc_lua_push_tf_table(lua_State *L)
{
  static const luaL_Reg none[] = {{NULL, NULL}};
  static const luaL_Reg tf_properties[] = {{"points", tf_points}, {"raw", tf_raw}, {"units", tf_units},
                                           {NULL, NULL}};
  lc_lua_new_type(L, TF, none, none, tf_properties);
  /* lodcast.tf{points} builds a TF; lodcast.tf.preset(name) looks one up. */
  lua_newtable(L);
  lua_pushcfunction(L, l_tf_preset);
  lua_setfield(L, -2, "preset");
  push_preset_names(L);
  lua_setfield(L, -2, "presets");
  lua_newtable(L);
  lua_pushcfunction(L, l_tf_new);
  lua_setfield(L, -2, "__call");
  lua_pushcfunction(L, tf_table_index);
  lua_setfield(L, -2, "__index");
  lua_setmetatable(L, -2);
}

int luaopen_lodcast(lua_State *L)
{
  static const luaL_Reg functions[] = {{"open", l_open}, {"preprocess", l_preprocess},
                                       {"renderer", l_renderer}, {"reference", l_reference}, {"diff", l_diff},
                                       {"select", l_select}, {"tfplot", l_tfplot},
                                       {"check_options", lc_lua_check_options_function},
                                       {NULL, NULL}};
  new_types(L);
  luaL_newlib(L, functions);
  lc_lua_push_tf_table(L);
  lua_setfield(L, -2, "tf");
  lua_newtable(L);
  lua_pushcfunction(L, l_image_load);
  lua_setfield(L, -2, "load");
  lua_pushcfunction(L, l_image_new);
  lua_setfield(L, -2, "new");
  lua_setfield(L, -2, "image");
  /* lodcast.camera{...} builds a camera; lodcast.camera.frame(vol, opts) frames a volume. */
  lua_newtable(L);
  lua_pushcfunction(L, l_camera_frame);
  lua_setfield(L, -2, "frame");
  lua_newtable(L);
  lua_pushcfunction(L, l_camera);
  lua_setfield(L, -2, "__call");
  lua_setmetatable(L, -2);
  lua_setfield(L, -2, "camera");
  /* lodcast.video, lodcast.progress and lodcast.quiet (`lodcast --quiet`: $LODCAST_QUIET) */
  lc_lua_open_video(L);
  const char *quiet = getenv("LODCAST_QUIET");
  lc_lua_open_progress(L, quiet && *quiet && strcmp(quiet, "0") != 0);
  return 1;
}
