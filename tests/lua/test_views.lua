-- Orientation and named views: volumes whose files place their voxels in world
-- by a non-identity affine (NRRD space directions, a NIfTI sform, a tilted
-- gantry) show the same anatomy from the same named view as the axis-aligned
-- original, through the OpenCL kernel and the CPU reference, and the LOD
-- policies see the same blocks at the same world places; a sheared (tilted
-- gantry) volume renders alike through both. The volumes are made
-- here from the VTK head (tests/data/ct-head-64x64x93-i16, 93 raw int16 slices).
--
-- The original: the head's voxels as they are in LPS, x to the left, y to the
-- back, z down (its top is at index z = 0), so directions diag(3.2, 3.2, -1.5).

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect, expect_error = harness.test, harness.expect, harness.expect_error
local format = string.format

local TMP = harness.scratch("views")
local HEAD = harness.data .. "/ct-head-64x64x93-i16"
local NX, NY, NZ = 64, 64, 93
local SIZE = 96
-- The golden images' bound (test_golden.lua): dE76 mean 0.5, max 10.
local MEAN_TOLERANCE, MAX_TOLERANCE = 0.5, 10

-- The voxels, one string of NX * NY int16 per slice.
local slices = {}
for z = 1, NZ do slices[z] = harness.read_file(format("%s/quarter.%d", HEAD, z)) end
local function voxel(i, j, k) -- 0-based, little-endian int16
  return string.unpack("<i2", slices[k + 1], 2 * (i + NX * j) + 1)
end

-- Writes the head with new index (i', j', k') = perm(i, j, k) as raw int16 and
-- returns its dims. perm maps old indices to new ones; dims gives new sizes.
local function write_raw(file, dims, old_of)
  local f = assert(io.open(file, "wb"))
  local row = {}
  for k = 0, dims[3] - 1 do
    for j = 0, dims[2] - 1 do
      for i = 0, dims[1] - 1 do row[i + 1] = string.pack("<i2", voxel(old_of(i, j, k))) end
      f:write(table.concat(row, "", 1, dims[1]))
    end
  end
  f:close()
end

local function vec(v) return format("(%.17g,%.17g,%.17g)", v[1], v[2], v[3]) end

-- A detached NRRD header for file.raw: directions d[1..3] (world vectors of
-- each index axis), origin o (voxel 0's centre), in `space`.
local function write_nhdr(file, raw, dims, space, d, o)
  local f = assert(io.open(file, "wb"))
  f:write(format("NRRD0004\ntype: short\ndimension: 3\nsizes: %d %d %d\nspace: %s\nspace directions: %s %s %s\n" ..
                 "space origin: %s\nendian: little\nencoding: raw\ndata file: %s\n",
                 dims[1], dims[2], dims[3], space, vec(d[1]), vec(d[2]), vec(d[3]), vec(o), raw:match("[^/]*$")))
  f:close()
end

-- A NIfTI-1 file (.nii) of int16 with the sform rows {a, b, c, t} (world = rows * (i, j, k, 1), RAS).
local function write_nifti(file, dims, rows, old_of)
  local raw = file .. ".tmp"
  write_raw(raw, dims, old_of)
  local h = {string.pack("<i4", 348), string.rep("\0", 36)}
  h[#h + 1] = string.pack("<i2i2i2i2i2i2i2i2", 3, dims[1], dims[2], dims[3], 1, 1, 1, 1)
  h[#h + 1] = string.rep("\0", 14)                              -- intent_p1..3, intent_code
  h[#h + 1] = string.pack("<i2i2i2", 4, 16, 0)                  -- datatype int16, bitpix, slice_start
  local norms = {}
  for c = 1, 3 do norms[c] = math.sqrt(rows[1][c] ^ 2 + rows[2][c] ^ 2 + rows[3][c] ^ 2) end
  h[#h + 1] = string.pack("<ffffffff", 1, norms[1], norms[2], norms[3], 0, 0, 0, 0)
  h[#h + 1] = string.pack("<fff", 352, 0, 0)                    -- vox_offset, scl_slope (0: none), scl_inter
  h[#h + 1] = string.rep("\0", 252 - 120)                       -- slice_end .. aux_file
  h[#h + 1] = string.pack("<i2i2", 0, 1)                        -- qform_code 0, sform_code 1 (scanner)
  h[#h + 1] = string.rep("\0", 24)                              -- quatern_b .. qoffset_z
  for r = 1, 3 do h[#h + 1] = string.pack("<ffff", rows[r][1], rows[r][2], rows[r][3], rows[r][4]) end
  h[#h + 1] = string.rep("\0", 16)                              -- intent_name
  h[#h + 1] = "n+1\0\0\0\0\0"                                   -- magic, no extension
  local header = table.concat(h)
  assert(#header == 352, "NIfTI header is " .. #header .. " bytes")
  local f = assert(io.open(file, "wb"))
  f:write(header, harness.read_file(raw))
  f:close()
  os.remove(raw)
end

local function prep(input, name)
  local out = TMP .. "/" .. name .. ".lcv"
  assert(lodcast.preprocess{input = input, output = out, quiet = true})
  return assert(lodcast.open(out))
end

local function same(i, j, k) return i, j, k end

-- The original, axis-aligned.
local D = {{3.2, 0, 0}, {0, 3.2, 0}, {0, 0, -1.5}}
local O = {0, 0, 0}
write_raw(TMP .. "/original.raw", {NX, NY, NZ}, same)
write_nhdr(TMP .. "/original.nhdr", "original.raw", {NX, NY, NZ}, "left-posterior-superior", D, O)
local original = prep(TMP .. "/original.nhdr", "original")

-- Permuted and flipped: new i' = NZ-1-k, j' = i, k' = NY-1-j, so the old
-- voxel (i, j, k) = (j', NY-1-k', NZ-1-i'); its world place is unchanged when
-- the directions are (-d3, d1, -d2) and the origin o + (NY-1) d2 + (NZ-1) d3.
local PDIMS = {NZ, NX, NY}
local function permuted_old(i, j, k) return j, NY - 1 - k, NZ - 1 - i end
local function neg(v) return {-v[1], -v[2], -v[3]} end
local PD = {neg(D[3]), D[1], neg(D[2])}
local PO = {}
for r = 1, 3 do PO[r] = O[r] + (NY - 1) * D[2][r] + (NZ - 1) * D[3][r] end
write_raw(TMP .. "/permuted.raw", PDIMS, permuted_old)
write_nhdr(TMP .. "/permuted.nhdr", "permuted.raw", PDIMS, "left-posterior-superior", PD, PO)
local permuted = prep(TMP .. "/permuted.nhdr", "permuted")

-- The same permuted voxels in a NIfTI, whose world is RAS: x and y of LPS negated.
local sform = {}
for r = 1, 3 do
  local s = r < 3 and -1 or 1
  sform[r] = {s * PD[1][r], s * PD[2][r], s * PD[3][r], s * PO[r]}
end
write_nifti(TMP .. "/permuted.nii", PDIMS, sform, permuted_old)
local nifti = prep(TMP .. "/permuted.nii", "permuted-nifti")

-- Mutations, to show the comparison can fail: the permuted voxels with the
-- original's directions (orientation not applied), and with one flip left out.
write_nhdr(TMP .. "/unapplied.nhdr", "permuted.raw", PDIMS, "left-posterior-superior", D, O)
local unapplied = prep(TMP .. "/unapplied.nhdr", "unapplied")
write_nhdr(TMP .. "/mirrored.nhdr", "permuted.raw", PDIMS, "left-posterior-superior", {D[3], D[1], neg(D[2])}, PO)
local mirrored = prep(TMP .. "/mirrored.nhdr", "mirrored")

-- A tilted gantry: the original's directions and origin rotated by R about
-- the world origin (25 degrees about x, then 10 about z).
local function rot(ax, deg)
  local c, s = math.cos(math.rad(deg)), math.sin(math.rad(deg))
  if ax == 1 then return {{1, 0, 0}, {0, c, -s}, {0, s, c}} end
  return {{c, -s, 0}, {s, c, 0}, {0, 0, 1}}
end
local function mat_mul(a, b)
  local m = {}
  for r = 1, 3 do
    m[r] = {}
    for c = 1, 3 do m[r][c] = a[r][1] * b[1][c] + a[r][2] * b[2][c] + a[r][3] * b[3][c] end
  end
  return m
end
local function apply(m, v) return {m[1][1] * v[1] + m[1][2] * v[2] + m[1][3] * v[3],
                                   m[2][1] * v[1] + m[2][2] * v[2] + m[2][3] * v[3],
                                   m[3][1] * v[1] + m[3][2] * v[2] + m[3][3] * v[3]} end
local R = mat_mul(rot(3, 10), rot(1, 25))
write_nhdr(TMP .. "/tilted.nhdr", "original.raw", {NX, NY, NZ}, "left-posterior-superior",
           {apply(R, D[1]), apply(R, D[2]), apply(R, D[3])}, apply(R, O))
local tilted = prep(TMP .. "/tilted.nhdr", "tilted")

-- A gantry tilted by 20 degrees: the slices stay in their planes, the slice
-- direction leans toward y (a sheared affine, as a tilted CT's DICOM gives).
local SHEAR = {D[1], D[2], {0, 1.5 * math.sin(math.rad(20)), -1.5 * math.cos(math.rad(20))}}
write_nhdr(TMP .. "/sheared.nhdr", "original.raw", {NX, NY, NZ}, "left-posterior-superior", SHEAR, O)
local sheared = prep(TMP .. "/sheared.nhdr", "sheared")

-- Skin and bone in the head's own units.
local TF = lodcast.tf{
  {0, 0, 0, 0, 0}, {450, 0.9, 0.6, 0.5, 0}, {600, 0.95, 0.7, 0.6, 0.04}, {1000, 0.95, 0.7, 0.6, 0.04},
  {1150, 1, 0.95, 0.85, 0}, {1300, 1, 0.97, 0.9, 0.7}, {3926, 1, 1, 1, 0.9}, raw = true,
}
local renderer = lodcast.renderer{width = SIZE, height = SIZE}
local function kernel(vol, cam) return renderer:render(vol, {camera = cam, tf = TF}) end
local function reference(vol, cam)
  return lodcast.reference(vol, {camera = cam, tf = TF, width = SIZE, height = SIZE})
end
local function passes(d) return d.mean < MEAN_TOLERANCE and d.max < MAX_TOLERANCE end

test("the files' affines are read as written", function()
  expect(original.space == "LPS" and nifti.space == "RAS" and permuted.space == "LPS", "spaces %s %s %s",
         original.space, nifti.space, permuted.space)
  for r = 1, 3 do
    for c = 1, 3 do
      expect(math.abs(permuted.affine[r][c] - PD[c][r]) < 1e-12, "permuted affine[%d][%d] %g, want %g", r, c,
             permuted.affine[r][c], PD[c][r])
      expect(math.abs(nifti.affine[r][c] - sform[r][c]) < 1e-6, "NIfTI affine[%d][%d] %g, want %g", r, c,
             nifti.affine[r][c], sform[r][c])
    end
    expect(math.abs(permuted.origin[r] - PO[r]) < 1e-9, "permuted origin[%d] %g, want %g", r, permuted.origin[r], PO[r])
  end
  local s = permuted.spacing
  expect(math.abs(s[1] - 1.5) < 1e-12 and math.abs(s[2] - 3.2) < 1e-12 and math.abs(s[3] - 3.2) < 1e-12,
         "permuted spacing %g %g %g (the columns' norms)", s[1], s[2], s[3])
end)

test("bounds, center and radius are the world box", function()
  -- z runs down from voxel 0's centre at 0: the box is [-(NZ - 0.5) * 1.5, 0.75]
  local b, c = original.bounds, original.center
  local want_lo, want_hi = {-1.6, -1.6, -(NZ - 0.5) * 1.5}, {NX * 3.2 - 1.6, NY * 3.2 - 1.6, 0.75}
  for a = 1, 3 do
    expect(math.abs(b[1][a] - want_lo[a]) < 1e-9 and math.abs(b[2][a] - want_hi[a]) < 1e-9,
           "bounds along %d: %g .. %g, want %g .. %g", a, b[1][a], b[2][a], want_lo[a], want_hi[a])
    expect(math.abs(c[a] - (want_lo[a] + want_hi[a]) / 2) < 1e-9, "center[%d] %g", a, c[a])
    for _, v in ipairs{permuted, nifti} do
      expect(math.abs(v.center[a] * ((v == nifti and a < 3) and -1 or 1) - c[a]) < 1e-4,
             "%s center[%d] %g, the original's %g", v.path, a, v.center[a], c[a])
    end
  end
  local r = 0
  for a = 1, 3 do r = r + ((want_hi[a] - want_lo[a]) / 2) ^ 2 end
  expect(math.abs(original.radius - math.sqrt(r)) < 1e-9, "radius %g, want %g", original.radius, math.sqrt(r))
end)

test("camera.frame: each view from its side, superior or anterior up", function()
  -- LPS: anterior is -y, left +x, superior +z; RAS: anterior +y, left -x
  local sides = {anterior = {2, -1, 3}, posterior = {2, 1, 3}, left = {1, 1, 3}, right = {1, -1, 3},
                 superior = {3, 1, 2}, inferior = {3, -1, 2}}
  for view, want in pairs(sides) do
    for _, v in ipairs{original, nifti} do
      local cam = lodcast.camera.frame(v, {view = view})
      local flip = (v == nifti and want[1] < 3) and -1 or 1
      local d = {}
      for a = 1, 3 do d[a] = cam.eye[a] - cam.target[a] end
      local axis = want[1]
      expect(d[axis] * want[2] * flip > 0 and math.abs(d[axis]) > v.radius, "%s of %s: eye %s from the target",
             view, v.space, table.concat(d, ","))
      for a = 1, 3 do
        if a ~= axis then expect(math.abs(d[a]) < 1e-9, "%s: eye off axis along %d", view, a) end
        expect(math.abs(cam.target[a] - v.center[a]) < 1e-9, "%s: target is not the centre", view)
      end
      local up = cam.up
      local up_sign = want[3] == 3 and 1 or -1 * ((v == nifti) and -1 or 1) -- anterior up: -y in LPS, +y in RAS
      expect(up[want[3]] == up_sign, "%s of %s: up %s", view, v.space, table.concat(up, ","))
    end
  end
  local o = lodcast.camera.frame(original, {view = "left", ortho = true, margin = 1})
  -- seen from the left, y runs across (204.8 mm) and z up (139.5 mm): the wider fits a square image
  expect(o.fov == nil and math.abs(o.ortho_height - math.max(NY * 3.2, NZ * 1.5)) < 1e-9, "ortho left: height %s",
         tostring(o.ortho_height))
  local boxed = lodcast.camera.frame(original, {box = {{0, 0, -10}, {10, 20, 0}}})
  expect(boxed.target[1] == 5 and boxed.target[2] == 10 and boxed.target[3] == -5, "box centre %s",
         table.concat(boxed.target, ","))
  expect_error(function() lodcast.camera.frame(original, {view = "front"}) end, {"view 'front'", "anterior"},
               "an unknown view")
  expect_error(function() lodcast.camera.frame(original, {margin = 0}) end, "margin", "margin 0")
  expect_error(function() lodcast.camera.frame(original, {box = {{0, 0, 0}, {-1, 1, 1}}}) end, "box",
               "an inverted box")
  expect_error(function() lodcast.camera.frame(original, {fvo = 3}) end, "unknown option 'fvo'", "a misspelt option")
end)

-- The views compared: the anterior one shows the face, superior up.
local VIEWS = {"anterior", "left", "superior"}

for _, case in ipairs{{"permuted NRRD", permuted}, {"permuted NIfTI (RAS sform)", nifti}} do
  local name, vol = case[1], case[2]
  test(name .. ": the same image from each named view, kernel and reference", function()
    for _, view in ipairs(VIEWS) do
      local a_cam, b_cam = lodcast.camera.frame(original, {view = view}), lodcast.camera.frame(vol, {view = view})
      local k = lodcast.diff(kernel(vol, b_cam), kernel(original, a_cam)).de76
      local r = lodcast.diff(reference(vol, b_cam), reference(original, a_cam)).de76
      print(format("   %-28s %-9s kernel dE76 mean %.4f max %.2f; reference mean %.4f max %.2f", name, view, k.mean,
                   k.max, r.mean, r.max))
      expect(passes(k) and passes(r), "%s from %s: kernel dE76 mean %.3f max %.2f, reference mean %.3f max %.2f",
             name, view, k.mean, k.max, r.mean, r.max)
    end
  end)
end

test("the comparison fails the permuted voxels without their directions, or with a flip left out", function()
  for _, case in ipairs{{"unapplied", unapplied}, {"mirrored", mirrored}} do
    local cam = lodcast.camera.frame(original, {view = "anterior"})
    local d = lodcast.diff(kernel(case[2], lodcast.camera.frame(case[2], {view = "anterior"})), kernel(original, cam)).de76
    print(format("   %-10s dE76 mean %.3f max %.2f", case[1], d.mean, d.max))
    expect(not passes(d), "%s passes as the original (dE76 mean %.3f, max %.2f)", case[1], d.mean, d.max)
  end
end)

-- A tilted gantry: the camera rotated with the volume sees what the original's saw.
local function rotated(cam)
  local t = {eye = apply(R, cam.eye), target = apply(R, cam.target), up = apply(R, cam.up)}
  if cam.fov then t.fov = cam.fov else t.ortho_height = cam.ortho_height end
  return lodcast.camera(t)
end

test("tilted gantry: the rotated camera gives the same image, kernel and reference", function()
  for _, view in ipairs{"anterior", "left"} do
    local cam = lodcast.camera.frame(original, {view = view})
    local k = lodcast.diff(kernel(tilted, rotated(cam)), kernel(original, cam)).de76
    local r = lodcast.diff(reference(tilted, rotated(cam)), reference(original, cam)).de76
    print(format("   tilted %-9s kernel dE76 mean %.4f max %.2f; reference mean %.4f max %.2f", view, k.mean, k.max,
                 r.mean, r.max))
    expect(passes(k) and passes(r), "tilted, %s: kernel dE76 mean %.3f max %.2f, reference mean %.3f max %.2f", view,
           k.mean, k.max, r.mean, r.max)
    local unrotated = lodcast.diff(kernel(tilted, cam), kernel(original, cam)).de76
    expect(not passes(unrotated), "tilted, %s: the unrotated camera passes too (mean %.3f)", view, unrotated.mean)
  end
end)

test("sheared (tilted gantry): kernel and reference agree; blocks sit where the directions put them", function()
  for _, view in ipairs{"anterior", "left", "superior"} do
    local cam = lodcast.camera.frame(sheared, {view = view})
    local d = lodcast.diff(kernel(sheared, cam), reference(sheared, cam)).de76
    print(format("   sheared %-9s kernel against reference dE76 mean %.4f max %.2f", view, d.mean, d.max))
    expect(passes(d), "sheared, %s: kernel against reference dE76 mean %.3f max %.2f", view, d.mean, d.max)
  end
  -- each block's centre: voxel centres at O + SHEAR * index, so a cell box's centre
  -- (cell coordinates, voxel i's centre at i + 0.5) is at O + SHEAR * (mid - 0.5)
  local cam = lodcast.camera.frame(sheared, {view = "anterior"})
  local worst = 0
  lodcast.select(sheared, {camera = cam, tf = TF, width = SIZE, height = SIZE, policy = function(b)
    local g, mid = b.grid_position, {}
    local dims = {NX, NY, NZ}
    for a = 1, 3 do mid[a] = (g[a] * 16 + math.min((g[a] + 1) * 16, dims[a])) / 2 - 0.5 end
    local d2 = 0
    for r = 1, 3 do
      local want = O[r] + SHEAR[1][r] * mid[1] + SHEAR[2][r] * mid[2] + SHEAR[3][r] * mid[3]
      worst = math.max(worst, math.abs(b.centre[r] - want))
      d2 = d2 + (b.centre[r] - cam.eye[r]) ^ 2
    end
    worst = math.max(worst, math.abs(b.distance - math.sqrt(d2)))
    return 0
  end})
  expect(worst < 1e-9, "sheared: block centres or distances off by %g mm", worst)
end)

test("tilted gantry: LOD policies see each block rotated, at the same distance", function()
  local cam = lodcast.camera.frame(original, {view = "left"})
  local function blocks(vol, c)
    local seen = {}
    local sel = lodcast.select(vol, {camera = c, tf = TF, width = SIZE, height = SIZE, policy = function(b)
      seen[b.index] = {centre = {b.centre[1], b.centre[2], b.centre[3]}, distance = b.distance,
                       size = b.screen_size, in_view = b.in_view}
      return 0
    end})
    return seen, sel
  end
  local a = blocks(original, cam)
  local b = blocks(tilted, rotated(cam))
  expect(#a == original.nblocks and #b == #a, "%d and %d blocks seen of %d", #a, #b, original.nblocks)
  for i = 1, #a do
    local want = apply(R, a[i].centre)
    for k = 1, 3 do
      expect(math.abs(b[i].centre[k] - want[k]) < 1e-9, "block %d: centre[%d] %g, the original's rotated %g", i, k,
             b[i].centre[k], want[k])
    end
    expect(math.abs(b[i].distance - a[i].distance) < 1e-9 and math.abs(b[i].size - a[i].size) < 1e-9,
           "block %d: distance %g / %g, screen size %g / %g", i, b[i].distance, a[i].distance, b[i].size, a[i].size)
    expect(b[i].in_view == a[i].in_view or b[i].in_view, "block %d: in view of the original only", i)
  end
  local sa = lodcast.select(original, {camera = cam, tf = TF, width = SIZE, height = SIZE, policy = "view"})
  local sb = lodcast.select(tilted, {camera = rotated(cam), tf = TF, width = SIZE, height = SIZE, policy = "view"})
  expect(sa.culled == sb.culled, "view policy: %d blocks culled, the original %d", sb.culled, sa.culled)
  for k = 0, original.nlevels - 1 do
    expect(sa.blocks_per_level[k] == sb.blocks_per_level[k], "view policy, level %d: %d blocks, the original %d", k,
           sb.blocks_per_level[k], sa.blocks_per_level[k])
  end
end)

harness.finish()
