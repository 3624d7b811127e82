#include "lua_api.h"

#include <lauxlib.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "brickfile.h"
#include "metrics.h"
#include "paths.h"
#include "lodcast.h"
#include "font.h"
#include "lua_lod.h"

#define VOLUME "lodcast.Volume"
#define RENDERER "lodcast.Renderer"
#define IMAGE "lodcast.Image"
#define TF "lodcast.TF"
#define CAMERA "lodcast.Camera"

typedef struct LVolume { lc_Brick *brick; lc_Reference *reference; } LVolume;
typedef struct LRenderer { lc_Renderer *renderer; uint32_t width, height; } LRenderer;
typedef struct LImage { lc_Image *image; } LImage;

#define tovolume(L, i) ((LVolume *)luaL_checkudata(L, i, VOLUME))
#define torenderer(L, i) ((LRenderer *)luaL_checkudata(L, i, RENDERER))
#define toimage(L, i) ((LImage *)luaL_checkudata(L, i, IMAGE))
#define totf(L, i) ((lc_TF *)luaL_checkudata(L, i, TF))
#define tocamera(L, i) ((lc_Camera *)luaL_checkudata(L, i, CAMERA))

/* A failure of the world: nil and the message. */
static int fail_result(lua_State *L, const lc_Err *err)
{
  luaL_pushfail(L);
  lua_pushstring(L, err->msg);
  return 2;
}

/* ---- small readers of option tables ---- */

static double opt_number(lua_State *L, int t, const char *key, double def)
{
  int type = lua_getfield(L, t, key);
  double v = def;
  if (type != LUA_TNIL) {
    if (!lua_isnumber(L, -1)) luaL_error(L, "option '%s' must be a number, got %s", key, luaL_typename(L, -1));
    v = lua_tonumber(L, -1);
  }
  lua_pop(L, 1);
  return v;
}

/* An integral option in [lo, hi]; checked here because casting an out-of-range
   double to an unsigned field is undefined behaviour. */
static lua_Integer opt_integer(lua_State *L, int t, const char *key, lua_Integer def, lua_Integer lo,
                               lua_Integer hi)
{
  lua_Integer v = def;
  if (lua_getfield(L, t, key) != LUA_TNIL) {
    int isint;
    v = lua_tointegerx(L, -1, &isint);
    if (!isint || v < lo || v > hi)
      luaL_error(L, "option '%s' must be an integer in %I..%I, got %s", key, lo, hi, luaL_tolstring(L, -1, NULL));
  }
  lua_pop(L, 1);
  return v;
}

static const char *opt_string(lua_State *L, int t, const char *key, const char *def)
{
  int type = lua_getfield(L, t, key);
  const char *v = def;
  if (type != LUA_TNIL) {
    if (type != LUA_TSTRING) luaL_error(L, "option '%s' must be a string, got %s", key, luaL_typename(L, -1));
    v = lua_tostring(L, -1);
  }
  lua_pop(L, 1); /* the string stays alive in the option table */
  return v;
}

/* Reads a {x, y, z} table at stack index i into v. */
static void read_vec3(lua_State *L, int i, const char *what, double v[3])
{
  if (!lua_istable(L, i)) luaL_error(L, "%s must be a table {x, y, z}, got %s", what, luaL_typename(L, i));
  for (int k = 0; k < 3; k++) {
    lua_geti(L, i, k + 1);
    if (!lua_isnumber(L, -1)) luaL_error(L, "%s[%d] must be a number", what, k + 1);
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

/* ---- volumes ---- */

static int volume_close(lua_State *L)
{
  LVolume *v = tovolume(L, 1);
  lc_reference_free(v->reference);
  lc_brick_close(v->brick);
  v->reference = NULL;
  v->brick = NULL;
  return 0;
}

static lc_Brick *checkbrick(lua_State *L, int i)
{
  LVolume *v = tovolume(L, i);
  if (!v->brick) luaL_argerror(L, i, "volume is closed");
  return v->brick;
}

static int volume_index(lua_State *L)
{
  const char *key = luaL_checkstring(L, 2);
  if (strcmp(key, "close") == 0) { /* idempotent, so reachable on a closed volume too */
    lua_pushcfunction(L, volume_close);
    return 1;
  }
  lc_Brick *b = checkbrick(L, 1);
  const lc_BrickHeader *h = lc_brick_header(b);
  if (strcmp(key, "dims") == 0 || strcmp(key, "grid") == 0) {
    const uint32_t *d = key[0] == 'd' ? h->dims : h->grid;
    lua_createtable(L, 3, 0);
    for (int k = 0; k < 3; k++) {
      lua_pushinteger(L, d[k]);
      lua_rawseti(L, -2, k + 1);
    }
  } else if (strcmp(key, "spacing") == 0) push_vec3(L, h->spacing);
  else if (strcmp(key, "range") == 0) {
    lua_createtable(L, 2, 0);
    lua_pushnumber(L, h->value_min);
    lua_rawseti(L, -2, 1);
    lua_pushnumber(L, h->value_max);
    lua_rawseti(L, -2, 2);
  } else if (strcmp(key, "block") == 0) lua_pushinteger(L, h->block);
  else if (strcmp(key, "levels") == 0) lua_pushinteger(L, h->levels);
  else if (strcmp(key, "blocks") == 0) lua_pushinteger(L, h->nblocks);
  else if (strcmp(key, "path") == 0) lua_pushstring(L, lc_brick_path(b));
  else lua_pushnil(L);
  return 1;
}

static int volume_tostring(lua_State *L)
{
  LVolume *v = tovolume(L, 1);
  if (!v->brick) lua_pushliteral(L, "lodcast.Volume (closed)");
  else lua_pushfstring(L, "lodcast.Volume (%s, %dx%dx%d)", lc_brick_path(v->brick), (int)lc_brick_header(v->brick)->dims[0],
                       (int)lc_brick_header(v->brick)->dims[1], (int)lc_brick_header(v->brick)->dims[2]);
  return 1;
}

static int l_open(lua_State *L)
{
  const char *path = luaL_checkstring(L, 1);
  LVolume *v = lua_newuserdatauv(L, sizeof *v, 0);
  v->brick = NULL;
  v->reference = NULL;
  luaL_setmetatable(L, VOLUME);
  lc_Err err = {0};
  if (!(v->brick = lc_brick_open(path, &err))) return fail_result(L, &err);
  return 1;
}

static int l_preprocess(lua_State *L)
{
  luaL_checktype(L, 1, LUA_TTABLE);
  const char *input = opt_string(L, 1, "input", NULL), *output = opt_string(L, 1, "output", NULL);
  if (!input || !output) return luaL_error(L, "preprocess needs input= and output=");
  lc_PrepOptions opt = lc_prep_defaults();
  opt.block = (uint32_t)opt_integer(L, 1, "block", opt.block, 1, INT32_MAX);
  opt.bins = (uint32_t)opt_integer(L, 1, "bins", opt.bins, 1, INT32_MAX);
  opt.zstd_level = (int)opt_integer(L, 1, "zstd", opt.zstd_level, INT32_MIN, INT32_MAX);
  opt.threads = (int)opt_integer(L, 1, "threads", opt.threads, 0, INT32_MAX);
  opt.progress = lua_getfield(L, 1, "quiet") == LUA_TNIL || !lua_toboolean(L, -1);
  lua_pop(L, 1);
  lc_Err err = {0};
  if (lc_prep_check_options(&opt, &err) != LC_OK) return luaL_error(L, "preprocess: %s", err.msg);
  lc_Source *src = lc_source_open(input, NULL, &err);
  if (!src) return fail_result(L, &err);
  int rc = lc_prep(src, output, &opt, NULL, &err);
  lc_source_close(src);
  if (rc != LC_OK) return fail_result(L, &err);
  lua_pushboolean(L, 1);
  return 1;
}

/* ---- transfer functions ---- */

static int l_tf_new(lua_State *L)
{
  /* Called as lodcast.tf{...}: argument 1 is the lodcast.tf table itself. */
  if (!lua_istable(L, 2))
    return luaL_error(L, "tf: expected a table of points {value, r, g, b, a}, got %s", luaL_typename(L, 2));
  int n = (int)luaL_len(L, 2);
  if (n < 1 || n > LC_TF_MAX_POINTS) return luaL_error(L, "tf: needs 1..%d points, got %d", LC_TF_MAX_POINTS, n);
  double (*points)[5] = lua_newuserdatauv(L, sizeof(double[5]) * (size_t)n, 0); /* scratch, collected */
  for (int i = 0; i < n; i++) {
    if (lua_geti(L, 2, i + 1) != LUA_TTABLE) return luaL_error(L, "tf: point %d must be a table {value, r, g, b, a}", i + 1);
    if (luaL_len(L, -1) != 5) return luaL_error(L, "tf: point %d must have 5 numbers {value, r, g, b, a}", i + 1);
    for (int c = 0; c < 5; c++) {
      lua_geti(L, -1, c + 1);
      if (!lua_isnumber(L, -1)) return luaL_error(L, "tf: point %d component %d must be a number", i + 1, c + 1);
      points[i][c] = lua_tonumber(L, -1);
      lua_pop(L, 1);
    }
    lua_pop(L, 1);
  }
  lua_getfield(L, 2, "raw");
  int raw = lua_toboolean(L, -1);
  lua_pop(L, 1);
  lc_TF *tf = lua_newuserdatauv(L, sizeof *tf, 0);
  luaL_setmetatable(L, TF);
  lc_Err err = {0};
  if (lc_tf_init(tf, (const double(*)[5])points, n, raw, &err) != LC_OK) return luaL_error(L, "tf: %s", err.msg);
  return 1;
}

static int l_tf_preset(lua_State *L)
{
  const char *name = luaL_checkstring(L, 1);
  lc_TF *tf = lua_newuserdatauv(L, sizeof *tf, 0);
  luaL_setmetatable(L, TF);
  lc_Err err = {0};
  if (lc_tf_preset(tf, name, &err) != LC_OK) return luaL_argerror(L, 1, err.msg);
  return 1;
}

static int tf_index(lua_State *L)
{
  lc_TF *tf = totf(L, 1);
  const char *key = luaL_checkstring(L, 2);
  if (strcmp(key, "points") == 0) {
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
  } else if (strcmp(key, "raw") == 0) lua_pushboolean(L, tf->raw_units);
  else lua_pushnil(L);
  return 1;
}

/* ---- cameras ---- */

/* Fills cam from the table at index t (the fields of lodcast.camera). */
static void camera_from_table(lua_State *L, int t, lc_Camera *cam)
{
  memset(cam, 0, sizeof *cam);
  if (!opt_vec3(L, t, "eye", cam->eye)) luaL_error(L, "camera needs eye = {x, y, z}");
  if (!opt_vec3(L, t, "target", cam->target)) luaL_error(L, "camera needs target = {x, y, z}");
  if (!opt_vec3(L, t, "up", cam->up)) cam->up[2] = 1;
  /* Present at all means orthographic, so a bad height is an error, not a silent perspective. */
  cam->ortho = lua_getfield(L, t, "ortho_height") != LUA_TNIL;
  int has_fov = lua_getfield(L, t, "fov") != LUA_TNIL;
  lua_pop(L, 2);
  if (cam->ortho && has_fov) luaL_error(L, "camera: set fov or ortho_height, not both");
  cam->ortho_height = opt_number(L, t, "ortho_height", 0);
  cam->fov = opt_number(L, t, "fov", 30);
  lc_Err err = {0};
  if (lc_camera_check(cam, &err) != LC_OK) luaL_error(L, "%s", err.msg);
}

static int l_camera(lua_State *L)
{
  luaL_checktype(L, 1, LUA_TTABLE);
  lc_Camera *cam = lua_newuserdatauv(L, sizeof *cam, 0);
  memset(cam, 0, sizeof *cam);
  luaL_setmetatable(L, CAMERA);
  camera_from_table(L, 1, cam);
  return 1;
}

static int camera_index(lua_State *L)
{
  lc_Camera *cam = tocamera(L, 1);
  const char *key = luaL_checkstring(L, 2);
  if (strcmp(key, "eye") == 0) push_vec3(L, cam->eye);
  else if (strcmp(key, "target") == 0) push_vec3(L, cam->target);
  else if (strcmp(key, "up") == 0) push_vec3(L, cam->up);
  else if (strcmp(key, "fov") == 0 && !cam->ortho) lua_pushnumber(L, cam->fov);
  else if (strcmp(key, "ortho_height") == 0 && cam->ortho) lua_pushnumber(L, cam->ortho_height);
  else lua_pushnil(L);
  return 1;
}

/* ---- render options ---- */

/* Reads render options from the table at index t into opt; the TF and levels
   buffers it points to are kept alive on the Lua stack until the call returns. */
static void read_render_options(lua_State *L, int t, const lc_Brick *b, lc_RenderOptions *opt)
{
  luaL_checktype(L, t, LUA_TTABLE);
  if (lua_getfield(L, t, "camera") == LUA_TNIL) luaL_error(L, "render options need camera=");
  if (luaL_testudata(L, -1, CAMERA)) opt->camera = *tocamera(L, lua_gettop(L));
  else if (lua_istable(L, -1)) camera_from_table(L, lua_gettop(L), &opt->camera);
  else luaL_error(L, "option 'camera' must be a lodcast.camera or a table, got %s", luaL_typename(L, -1));
  lua_pop(L, 1);
  if (lua_getfield(L, t, "tf") == LUA_TNIL) luaL_error(L, "render options need tf=");
  if (lua_type(L, -1) == LUA_TSTRING) {
    lc_TF *tf = lua_newuserdatauv(L, sizeof *tf, 0);
    lc_Err err = {0};
    if (lc_tf_preset(tf, lua_tostring(L, -2), &err) != LC_OK) luaL_error(L, "%s", err.msg);
    opt->tf = tf;
  } else {
    if (!luaL_testudata(L, -1, TF)) luaL_error(L, "option 'tf' must be a lodcast.tf or a preset name, got %s", luaL_typename(L, -1));
    opt->tf = lua_touserdata(L, -1);
  }
  /* the TF userdata stays on the stack */
  opt->step = opt_number(L, t, "step", opt->step);
  opt->ert = opt_number(L, t, "ert", opt->ert);
  opt->tf_size = (uint32_t)opt_integer(L, t, "tf_size", opt->tf_size, 0, INT32_MAX);
  const char *sampling = opt_string(L, t, "sampling", "ii");
  if (strcmp(sampling, "ii") != 0 && strcmp(sampling, "nb") != 0)
    luaL_error(L, "option 'sampling' must be \"nb\" or \"ii\", got \"%s\"", sampling);
  opt->sampling = sampling[0] == 'i' ? LC_II : LC_NB;
  opt->level = (int)opt_integer(L, t, "level", 0, 0, (lua_Integer)lc_brick_header(b)->levels - 1);
  opt_vec3(L, t, "background", opt->background);
  if (lua_getfield(L, t, "levels") != LUA_TNIL) {
    if (!lua_istable(L, -1)) luaL_error(L, "option 'levels' must be a table of levels, one per block");
    int lt = lua_gettop(L);
    lua_Integer n = luaL_len(L, lt);
    if (n != (lua_Integer)lc_brick_header(b)->nblocks)
      luaL_error(L, "option 'levels' must have one level per block: the volume has %d blocks, the table %I entries",
                 (int)lc_brick_header(b)->nblocks, n);
    uint8_t *levels = lua_newuserdatauv(L, lc_brick_header(b)->nblocks, 0);
    for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
      lua_geti(L, lt, (lua_Integer)i + 1);
      int isnum;
      lua_Integer l = lua_tointegerx(L, -1, &isnum);
      if (!isnum || lua_type(L, -1) != LUA_TNUMBER || l < 0 || l >= (lua_Integer)lc_brick_header(b)->levels)
        luaL_error(L, "option 'levels': block %d has level %s (levels are 0..%d)", (int)i + 1,
                   luaL_tolstring(L, -1, NULL), (int)lc_brick_header(b)->levels - 1);
      levels[i] = (uint8_t)l;
      lua_pop(L, 1);
    }
    opt->levels = levels;
  } else {
    lua_pushnil(L);
  }
  /* stack: levels table (or nil), levels buffer (or nil) — kept until return */
  if (lua_getfield(L, t, "selection") != LUA_TNIL) {
    if (!lua_istable(L, -1)) luaL_error(L, "option 'selection' must be what lodcast.select returned");
    int st = lua_gettop(L);
    /* nil entries mean culled, so a selection made for another volume would
       silently cull the rest: its block count, when it has one, must match. */
    if (lua_getfield(L, st, "blocks") != LUA_TNIL && lua_tointeger(L, -1) != (lua_Integer)lc_brick_header(b)->nblocks)
      luaL_error(L, "option 'selection' is for %d blocks; this volume has %d", (int)lua_tointeger(L, -1),
                 (int)lc_brick_header(b)->nblocks);
    lua_pop(L, 1);
    uint8_t *levels = lua_newuserdatauv(L, lc_brick_header(b)->nblocks, 0);
    for (uint32_t i = 0; i < lc_brick_header(b)->nblocks; i++) {
      int isnum;
      lua_geti(L, st, (lua_Integer)i + 1);
      lua_Integer l = lua_tointegerx(L, -1, &isnum);
      if (lua_isnil(L, -1)) levels[i] = LC_LEVEL_CULLED;
      else if (isnum && lua_type(L, -1) == LUA_TNUMBER && l >= 0 && l < (lua_Integer)lc_brick_header(b)->levels) levels[i] = (uint8_t)l;
      else luaL_error(L, "option 'selection': block %d has level %s", (int)i + 1, luaL_tolstring(L, -1, NULL));
      lua_pop(L, 1);
    }
    opt->levels = levels;
  }
}

/* Runs the selection that opts.lod (at index t) asks for, if any, and points
   opt->levels at it; returns 1 and leaves the selection's stats on the stack. */
static int apply_lod(lua_State *L, int t, const lc_Brick *b, lc_RenderOptions *opt)
{
  if (lua_getfield(L, t, "lod") == LUA_TNIL) {
    lua_pop(L, 1);
    return 0;
  }
  int lt = lua_gettop(L);
  lc_LodOptions lo = {.tf = opt->tf, .camera = opt->camera, .width = opt->width, .height = opt->height};
  lc_lua_lod_options(L, lt, b, &lo);
  lc_Selection sel;
  lc_lua_lod_select(L, b, &lo, &sel);
  opt->levels = sel.levels; /* kept alive by the userdata on the stack */
  lc_lua_push_lod_stats(L, &sel, (int)lc_brick_header(b)->levels);
  return 1;
}

/* ---- images ---- */

static LImage *push_image(lua_State *L)
{
  LImage *im = lua_newuserdatauv(L, sizeof *im, 1);
  im->image = NULL;
  luaL_setmetatable(L, IMAGE);
  return im;
}

static lc_Image *checkimage(lua_State *L, int i)
{
  LImage *im = toimage(L, i);
  if (!im->image) luaL_argerror(L, i, "image is freed");
  return im->image;
}

static int image_gc(lua_State *L)
{
  LImage *im = toimage(L, 1);
  lc_image_free(im->image);
  im->image = NULL;
  return 0;
}

static void set_number(lua_State *L, const char *key, double v)
{
  lua_pushnumber(L, v);
  lua_setfield(L, -2, key);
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
  lua_pushinteger(L, (lua_Integer)st->samples);
  lua_setfield(L, -2, "samples");
  lua_pushinteger(L, (lua_Integer)st->atlas_bytes);
  lua_setfield(L, -2, "atlas_bytes");
  lua_pushboolean(L, st->atlas_reused);
  lua_setfield(L, -2, "atlas_reused");
  lua_pushinteger(L, st->culled);
  lua_setfield(L, -2, "culled");
  lc_lua_push_level_counts(L, st->blocks_per_level, (int)lc_brick_header(b)->levels);
  lua_setfield(L, -2, "blocks_per_level");
  lua_setiuservalue(L, -2, 1);
}

static int image_index(lua_State *L)
{
  lc_Image *img = checkimage(L, 1);
  const char *key = luaL_checkstring(L, 2);
  if (strcmp(key, "width") == 0) lua_pushinteger(L, img->width);
  else if (strcmp(key, "height") == 0) lua_pushinteger(L, img->height);
  else if (strcmp(key, "stats") == 0) lua_getiuservalue(L, 1, 1);
  else {
    luaL_getmetafield(L, 1, "methods");
    lua_getfield(L, -1, key);
  }
  return 1;
}

static int image_save(lua_State *L)
{
  lc_Image *img = checkimage(L, 1);
  const char *path = luaL_checkstring(L, 2);
  lc_Err err = {0};
  if (lc_image_save_png(img, path, &err) != LC_OK) return fail_result(L, &err);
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

static int image_text(lua_State *L)
{
  lc_Image *img = checkimage(L, 1);
  int x = (int)luaL_checkinteger(L, 2), y = (int)luaL_checkinteger(L, 3);
  const char *text = luaL_checkstring(L, 4);
  int scale = (int)luaL_optinteger(L, 5, 1);
  luaL_argcheck(L, scale >= 1 && scale <= 16, 5, "scale must be 1..16");
  uint8_t rgba[4];
  read_color(L, 6, rgba);
  if (lua_isnoneornil(L, 6)) rgba[0] = rgba[1] = rgba[2] = 255;
  lua_pushinteger(L, lc_image_draw_text(img, x, y, text, scale, rgba));
  return 1;
}

/* img:fill(x, y, w, h, {r,g,b}): a filled rectangle, clipped to the image. */
static int image_fill(lua_State *L)
{
  lc_Image *img = checkimage(L, 1);
  lua_Integer x = luaL_checkinteger(L, 2), y = luaL_checkinteger(L, 3);
  lua_Integer w = luaL_checkinteger(L, 4), h = luaL_checkinteger(L, 5);
  luaL_argcheck(L, x >= INT32_MIN && x <= INT32_MAX, 2, "x out of range");
  luaL_argcheck(L, y >= INT32_MIN && y <= INT32_MAX, 3, "y out of range");
  luaL_argcheck(L, w >= 0 && w <= INT32_MAX, 4, "width must be 0..2^31-1");
  luaL_argcheck(L, h >= 0 && h <= INT32_MAX, 5, "height must be 0..2^31-1");
  luaL_checktype(L, 6, LUA_TTABLE);
  uint8_t rgba[4];
  read_color(L, 6, rgba);
  lc_image_fill_rect(img, (int)x, (int)y, (int)w, (int)h, rgba);
  return 0;
}

/* img:line(x0, y0, x1, y1, {r,g,b}): a one-pixel line, both ends included, clipped. */
static int image_line(lua_State *L)
{
  lc_Image *img = checkimage(L, 1);
  int c[4];
  for (int i = 0; i < 4; i++) {
    lua_Integer v = luaL_checkinteger(L, i + 2);
    luaL_argcheck(L, v >= INT32_MIN && v <= INT32_MAX, i + 2, "coordinate out of range");
    c[i] = (int)v;
  }
  luaL_checktype(L, 6, LUA_TTABLE);
  uint8_t rgba[4];
  read_color(L, 6, rgba);
  lc_image_draw_line(img, c[0], c[1], c[2], c[3], rgba);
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
  if (!(im->image = lc_image_load_png(path, &err))) return fail_result(L, &err);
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

static int renderer_gc(lua_State *L)
{
  LRenderer *r = torenderer(L, 1);
  lc_renderer_free(r->renderer);
  r->renderer = NULL;
  return 0;
}

static int l_renderer(lua_State *L)
{
  if (lua_isnoneornil(L, 1)) lua_newtable(L);
  luaL_checktype(L, 1, LUA_TTABLE);
  double w = opt_number(L, 1, "width", 512), h = opt_number(L, 1, "height", 512);
  const char *device = opt_string(L, 1, "device", NULL);
  lua_getfield(L, 1, "verbose");
  int verbose = lua_toboolean(L, -1);
  lua_pop(L, 1);
  if (!(w >= 1 && w <= LC_MAX_IMAGE_SIDE && h >= 1 && h <= LC_MAX_IMAGE_SIDE) || w != floor(w) || h != floor(h))
    return luaL_error(L, "renderer: width and height must be integers in 1..%d", LC_MAX_IMAGE_SIDE);
  LRenderer *r = lua_newuserdatauv(L, sizeof *r, 0);
  r->renderer = NULL;
  r->width = (uint32_t)w;
  r->height = (uint32_t)h;
  luaL_setmetatable(L, RENDERER);
  lc_Err err = {0};
  lc_RendererConfig cfg;
  char kernels[4200];
  if (lc_frontend_renderer_config(device, verbose, kernels, sizeof kernels, &cfg) != 0) {
    lc_fail(&err, LC_E_IO, "cannot find the kernels folder (set LODCAST_DATA to the folder holding kernels/)");
    return fail_result(L, &err);
  }
  if (!(r->renderer = lc_renderer_new(&cfg, &err))) return fail_result(L, &err);
  return 1;
}

static int renderer_render(lua_State *L)
{
  LRenderer *r = torenderer(L, 1);
  if (!r->renderer) return luaL_argerror(L, 1, "renderer is closed");
  lc_Brick *b = checkbrick(L, 2);
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = r->width;
  opt.height = r->height;
  read_render_options(L, 3, b, &opt);
  int has_lod = apply_lod(L, 3, b, &opt);
  int lod_stats = lua_gettop(L);
  lc_Err err = {0};
  lc_RenderStats st;
  LImage *im = push_image(L);
  int rc = lc_render(r->renderer, b, &opt, &im->image, &st, &err);
  if (rc == LC_E_USAGE || rc == LC_E_RANGE) return luaL_error(L, "render: %s", err.msg);
  if (rc != LC_OK) return fail_result(L, &err);
  attach_stats(L, &st, b);
  if (has_lod) {
    lua_getiuservalue(L, -1, 1);
    lua_pushvalue(L, lod_stats);
    lua_setfield(L, -2, "lod");
    lua_pop(L, 1);
  }
  return 1;
}

static int renderer_index(lua_State *L)
{
  LRenderer *r = torenderer(L, 1);
  const char *key = luaL_checkstring(L, 2);
  if (strcmp(key, "device") == 0 && r->renderer) lua_pushstring(L, lc_renderer_device(r->renderer));
  else if (strcmp(key, "width") == 0) lua_pushinteger(L, r->width);
  else if (strcmp(key, "height") == 0) lua_pushinteger(L, r->height);
  else if (strcmp(key, "render") == 0) lua_pushcfunction(L, renderer_render);
  else lua_pushnil(L);
  return 1;
}

static int l_reference(lua_State *L)
{
  LVolume *v = tovolume(L, 1);
  lc_Brick *b = checkbrick(L, 1);
  lc_RenderOptions opt = lc_render_defaults();
  luaL_checktype(L, 2, LUA_TTABLE);
  opt.width = (uint32_t)opt_integer(L, 2, "width", 512, 1, LC_MAX_IMAGE_SIDE);
  opt.height = (uint32_t)opt_integer(L, 2, "height", 512, 1, LC_MAX_IMAGE_SIDE);
  read_render_options(L, 2, b, &opt);
  lc_Err err = {0};
  if (!v->reference && !(v->reference = lc_reference_new(b, &err))) return fail_result(L, &err);
  lc_RenderStats st;
  LImage *im = push_image(L);
  int rc = lc_reference_render(v->reference, &opt, &im->image, &st, &err);
  if (rc == LC_E_USAGE || rc == LC_E_RANGE) return luaL_error(L, "reference: %s", err.msg);
  if (rc != LC_OK) return fail_result(L, &err);
  attach_stats(L, &st, b);
  return 1;
}

/* lodcast.select(vol, {camera=, tf=, width=, height=, policy=, threshold=, level=,
   budget_mb=}): the level of each block (nil when culled) as the array part,
   with the selection's stats as fields. */
static int l_select(lua_State *L)
{
  lc_Brick *b = checkbrick(L, 1);
  luaL_checktype(L, 2, LUA_TTABLE);
  lc_RenderOptions ro = lc_render_defaults();
  ro.width = (uint32_t)opt_integer(L, 2, "width", 512, 1, LC_MAX_IMAGE_SIDE);
  ro.height = (uint32_t)opt_integer(L, 2, "height", 512, 1, LC_MAX_IMAGE_SIDE);
  read_render_options(L, 2, b, &ro);
  lc_LodOptions lo = {.tf = ro.tf, .camera = ro.camera, .width = ro.width, .height = ro.height};
  lc_lua_lod_options(L, 2, b, &lo);
  lc_Selection sel;
  lc_lua_lod_select(L, b, &lo, &sel);
  lc_lua_push_lod_stats(L, &sel, (int)lc_brick_header(b)->levels);
  lua_pushinteger(L, (lua_Integer)sel.nblocks);
  lua_setfield(L, -2, "blocks");
  for (uint32_t i = 0; i < sel.nblocks; i++) {
    if (sel.levels[i] == LC_LEVEL_CULLED) continue;
    lua_pushinteger(L, sel.levels[i]);
    lua_rawseti(L, -2, (lua_Integer)i + 1);
  }
  return 1;
}

/* ---- module ---- */

static void new_type(lua_State *L, const char *name, const luaL_Reg *meta)
{
  luaL_newmetatable(L, name);
  luaL_setfuncs(L, meta, 0);
  lua_pop(L, 1);
}

int luaopen_lodcast(lua_State *L)
{
  static const luaL_Reg volume_meta[] = {{"__index", volume_index}, {"__gc", volume_close},
                                         {"__close", volume_close}, {"__tostring", volume_tostring}, {NULL, NULL}};
  static const luaL_Reg renderer_meta[] = {{"__index", renderer_index}, {"__gc", renderer_gc},
                                           {"__close", renderer_gc}, {NULL, NULL}};
  static const luaL_Reg image_meta[] = {{"__index", image_index}, {"__gc", image_gc}, {"__close", image_gc}, {NULL, NULL}};
  static const luaL_Reg image_methods[] = {{"save", image_save}, {"blit", image_blit}, {"text", image_text},
                                           {"pixel", image_pixel}, {"fill", image_fill},
                                           {"line", image_line}, {NULL, NULL}};
  static const luaL_Reg tf_meta[] = {{"__index", tf_index}, {NULL, NULL}};
  static const luaL_Reg camera_meta[] = {{"__index", camera_index}, {NULL, NULL}};
  static const luaL_Reg functions[] = {{"open", l_open}, {"preprocess", l_preprocess}, {"camera", l_camera},
                                       {"renderer", l_renderer}, {"reference", l_reference}, {"diff", l_diff},
                                       {"select", l_select},
                                       {NULL, NULL}};
  new_type(L, VOLUME, volume_meta);
  new_type(L, RENDERER, renderer_meta);
  new_type(L, TF, tf_meta);
  new_type(L, CAMERA, camera_meta);
  luaL_newmetatable(L, IMAGE);
  luaL_setfuncs(L, image_meta, 0);
  luaL_newlib(L, image_methods);
  lua_setfield(L, -2, "methods");
  lua_pop(L, 1);

  luaL_newlib(L, functions);
  /* lodcast.tf{points} builds a TF; lodcast.tf.preset(name) looks one up. */
  lua_newtable(L);
  lua_pushcfunction(L, l_tf_preset);
  lua_setfield(L, -2, "preset");
  lua_pushstring(L, lc_tf_preset_names());
  lua_setfield(L, -2, "presets");
  lua_newtable(L);
  lua_pushcfunction(L, l_tf_new);
  lua_setfield(L, -2, "__call");
  lua_setmetatable(L, -2);
  lua_setfield(L, -2, "tf");
  lua_newtable(L);
  lua_pushcfunction(L, l_image_load);
  lua_setfield(L, -2, "load");
  lua_pushcfunction(L, l_image_new);
  lua_setfield(L, -2, "new");
  lua_setfield(L, -2, "image");
  return 1;
}
