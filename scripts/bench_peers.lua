-- make bench-peers: lodcast against a peer, VTK 9.1's vtkFixedPointVolumeRayCastMapper
-- (scripts/bench_peers.py, 2 threads), on the same orbits, TF and step.
--
--   lodcast scripts/bench_peers.lua [--lodcast=BIN] [--python=PYTHON] [--out=DIR]
--       [--frames=36] [--size=512] [--runs=3] [--datasets=ct-chest,bonsai]
--
-- For each dataset, prepped into a temporary folder (block 16) and exported at L0 as
-- NRRD for VTK: an orbit of FRAMES orthographic frames at SIZE x SIZE, step 0.5 voxel,
-- unshaded, rendered by VTK, by lodcast at L0 with nb and with ii sampling, by lodcast
-- with ii under LOD budgets of 4:1 and 8:1, and at 8:1 with nb, and with nb and ii
-- sampling adaptively (CONFIGS below). Each configuration runs as its own
-- process, the configurations alternate, and each figure is the median over RUNS of the
-- run's median ms per frame (after one warm-up frame; lodcast's is the frame's total,
-- its LOD selection included, VTK's the wall time of Render()). Each configuration's
-- frame 1 is compared with lodcast's CPU reference image of that frame (CIE76 Delta E,
-- mean and p99); DIR (default out/bench-peers) keeps those PNGs. PYTHON (default
-- /usr/bin/python3, the one Debian's python3-vtk9 is built for) runs the VTK side under
-- xvfb-run.
local measure = dofile(lodcast.files.dirname(arg[0]) .. "/measure.lua")
local median = measure.median
local opt = {frames = 36, size = 512, runs = 3, step = 0.5, datasets = "ct-chest,bonsai", out = "out/bench-peers",
             lodcast = "build/lodcast", python = "/usr/bin/python3"}
for _, a in ipairs(arg) do
  local k, v = a:match("^%-%-([%w_]+)=(.*)$")
  if not k then error("bench_peers: bad argument " .. a, 0) end
  opt[k] = tonumber(v) or v
end

-- The TF points are normalised values (lodcast's default); the VTK side maps them to
-- data units over the volume's range.
local DATASETS = {
  ["ct-chest"] = {input = "samples/data/ct-chest-256x256x133-u8/LIDC2.mha", tf = lodcast.tf.preset("ct-skin-bone").points},
  bonsai = {input = "tests/data/bonsai-256-u8/bonsai.nii.gz",
            tf = {{0.00, 0, 0, 0, 0}, {0.12, 0.2, 0.5, 0.1, 0}, {0.25, 0.3, 0.7, 0.2, 0.1},
                  {0.45, 0.7, 0.5, 0.3, 0.5}, {1.00, 1, 1, 1, 0.9}}},
}
-- The configurations, in the order they alternate: VTK, then lodcast's sampling, the
-- data reduction its LOD budget asks for and whether it samples adaptively (thesis eq.
-- 3.26-3.27: 2^level steps in coarse blocks); the issue's targets beside them. `nb` names
-- the configuration whose time ii is compared with (ii/nb).
local CONFIGS = {
  {name = "vtk", label = "VTK fixed-point", target = ""},
  {name = "nb", label = "lodcast L0 nb", sampling = "nb", target = "<= 0.50x, dE <= 1"},
  {name = "ii", label = "lodcast L0 ii", sampling = "ii", nb = "nb", target = "<= 0.50x, dE <= 1; <= 1.3x nb"},
  {name = "lod4", label = "lodcast LOD 4:1 ii", sampling = "ii", reduction = 4, target = ""},
  {name = "lod8nb", label = "lodcast LOD 8:1 nb", sampling = "nb", reduction = 8, target = "<= 0.25x, dE <= 2.3"},
  {name = "lod8", label = "lodcast LOD 8:1 ii", sampling = "ii", reduction = 8, nb = "lod8nb",
   target = "<= 0.25x, dE <= 2.3; <= 1.3x nb"},
  {name = "lod8nba", label = "LOD 8:1 nb adaptive", sampling = "nb", reduction = 8, adaptive = true,
   target = "<= 0.25x, dE <= 2.3"},
  {name = "lod8a", label = "LOD 8:1 ii adaptive", sampling = "ii", reduction = 8, adaptive = true, nb = "lod8nba",
   target = "<= 0.25x, dE <= 2.3; <= 1.3x nb"},
}

-- The orbit: around the box's centre, 20 degrees up, z up; the view height is a bit
-- under the bounding sphere's diameter, which still holds the whole box from every
-- azimuth at that elevation.
local function orbit(vol)
  local c, r = measure.centre_radius(vol)
  return lodcast.path.orbit{frames = opt.frames, radius = 2.6 * r, elevation = 20, target = c,
                            ortho_height = 1.8 * r}
end

-- Full-resolution bytes as the selection counts them (edge blocks whole), so a budget
-- of full / N gives the data reduction N that img.stats.lod reports.
local function full_mb(vol, cam, tf)
  return lodcast.select(vol, {camera = cam, tf = tf, policy = "fixed", level = 0}).bytes / 1048576
end

-- One lodcast configuration, in this process: saves frame 1 to PNG and prints one
-- RESULT line.
local function run_child(c, file, tfpoints, png)
  local vol = assert(lodcast.open(file))
  local cams, tf = orbit(vol), lodcast.tf(tfpoints)
  local r = assert(lodcast.renderer{width = opt.size, height = opt.size})
  local o = {tf = tf, step = opt.step, sampling = c.sampling, adaptive = c.adaptive}
  if c.reduction then
    -- hybrid at threshold 0: the budget alone sets the data reduction
    o.lod = {policy = "hybrid", threshold = 0, budget_mb = full_mb(vol, cams[1], tf) / c.reduction}
  else
    o.level = 0
  end
  local function frame(cam)
    o.camera = cam
    return assert(r:render(vol, o))
  end
  frame(cams[1]):close() -- builds the kernel and fills the atlas
  local ms, reductions = {}, {}
  for i, cam in ipairs(cams) do
    local img = frame(cam)
    local st = img.stats
    ms[i] = st.ms.total + (st.lod and st.lod.ms or 0)
    reductions[i] = st.lod and st.lod.data_reduction or 1
    if i == 1 then assert(img:save(png)) end
    img:close()
  end
  print(string.format("RESULT median=%.2f reduction=%.2f", median(ms), median(reductions)))
end

-- JSON for the scene file: tables with a list part are arrays, others objects.
local function json(v)
  if type(v) == "string" then return '"' .. v:gsub('[\\"]', "\\%0") .. '"' end
  if type(v) ~= "table" then return string.format("%.17g", v) end
  local parts = {}
  if #v > 0 then
    for i, x in ipairs(v) do parts[i] = json(x) end
    return "[" .. table.concat(parts, ", ") .. "]"
  end
  for k, x in pairs(v) do parts[#parts + 1] = json(k) .. ": " .. json(x) end
  table.sort(parts)
  return "{" .. table.concat(parts, ", ") .. "}"
end

-- The cameras in the frame of VTK's image, which bench_peers.py places as a file
-- without orientation (voxel centres at (i + 1/2) spacing): p = R^T (w - origin) +
-- spacing / 2, R the affine's directions (its columns over the spacings). A rotation
-- (the chest's MetaImage turns y and z) keeps the image; a mirror would flip it.
local function in_voxel_frame(vol, cams)
  local A, o, s = vol.affine, vol.origin, vol.spacing
  local det = A[1][1] * (A[2][2] * A[3][3] - A[2][3] * A[3][2]) - A[1][2] * (A[2][1] * A[3][3] - A[2][3] * A[3][1])
              + A[1][3] * (A[2][1] * A[3][2] - A[2][2] * A[3][1])
  if det < 0 then error("bench_peers: the volume's affine mirrors it; VTK's copy would be mirrored too", 0) end
  local function direction(v)
    local out = {}
    for j = 1, 3 do out[j] = (A[1][j] * v[1] + A[2][j] * v[2] + A[3][j] * v[3]) / s[j] end
    return out
  end
  local function point(w)
    local p = direction{w[1] - o[1], w[2] - o[2], w[3] - o[3]}
    for j = 1, 3 do p[j] = p[j] + 0.5 * s[j] end
    return p
  end
  local out = {}
  for i, c in ipairs(cams) do
    out[i] = {eye = point(c.eye), target = point(c.target), up = direction(c.up), ortho_height = c.ortho_height}
  end
  return out
end

-- The scene for the VTK side: volume, TF, step, size, cameras and where frame 1 goes.
local function write_scene(path, vol, nrrd, tfpoints, cams, png)
  local f = assert(io.open(path, "w"))
  assert(f:write(json{nrrd = nrrd, dims = vol.dims, spacing = vol.spacing, range = vol.range, tf = tfpoints,
                      step = opt.step, width = opt.size, height = opt.size, cameras = in_voxel_frame(vol, cams),
                      png = png}, "\n"))
  assert(f:close())
end

if opt.child then
  for _, c in ipairs(CONFIGS) do
    if c.name == opt.child then return run_child(c, opt.volume, DATASETS[opt.name].tf, opt.png) end
  end
  error("bench_peers: unknown configuration " .. opt.child, 0)
end

-- ---- the driver ----
local q = lodcast.files.shell_quote
local work = string.format("%s/lodcast-bench-peers-%d", os.getenv("TMPDIR") or "/tmp", os.time())
lodcast.files.mkdir(work)
lodcast.files.mkdir(opt.out)
local vtk = "xvfb-run -a " .. q(opt.python) .. " " .. q((arg[0]:gsub("%.lua$", ".py")))

-- Runs a command; returns its output's RESULT fields.
local function run(cmd, what)
  local p = assert(io.popen(cmd .. " 2>&1"))
  local out = p:read("a")
  p:close()
  local line = out:match("RESULT ([^\n]*)")
  if not line then error("bench_peers: " .. what .. " printed no result:\n" .. out, 0) end
  local r = {}
  for k, v in line:gmatch("([%w_]+)=([%d%.%-]+)") do r[k] = tonumber(v) end
  return r
end

-- The command line of a configuration's process.
local function command(c, name, file, scene, png)
  if c.name == "vtk" then return vtk .. " " .. q(scene) end
  return string.format("%s %s --child=%s --volume=%s --name=%s --png=%s --frames=%d --size=%d --step=%g",
    q(opt.lodcast), q(arg[0]), c.name, q(file), name, q(png), opt.frames, opt.size, opt.step)
end

local p = assert(io.popen(vtk .. " --version 2>&1"))
local out = p:read("a")
p:close()
local version = out:match("VTK [%d.]+") or error("bench_peers: VTK does not run:\n" .. out, 0)
print(string.format("lodcast against %s vtkFixedPointVolumeRayCastMapper (2 threads): %dx%d, orbit of %d "
  .. "orthographic frames, step %g voxel, unshaded, trilinear; ms/frame: medians of %d runs, configurations "
  .. "alternating; Delta E: CIE76 of frame 1 against lodcast's CPU reference", version, opt.size, opt.size,
  opt.frames, opt.step, opt.runs))
for name in tostring(opt.datasets):gmatch("[^,]+") do
  local d = DATASETS[name] or error("bench_peers: unknown dataset " .. name, 0)
  local base = work .. "/" .. name
  local file, nrrd, scene = base .. ".lcv", base .. ".nrrd", base .. ".json"
  assert(lodcast.preprocess{input = d.input, output = file, block = 16, quiet = true})
  assert(os.execute(string.format("%s export %s --level 0 -o %s", q(opt.lodcast), q(file), q(nrrd))))
  local vol = assert(lodcast.open(file))
  local cams = orbit(vol)
  local png, cmds, runs = {}, {}, {}
  for _, c in ipairs(CONFIGS) do
    png[c.name] = string.format("%s/%s-%s.png", opt.out, name, c.name)
    cmds[c.name] = command(c, name, file, scene, png[c.name])
    runs[c.name] = {}
  end
  write_scene(scene, vol, nrrd, d.tf, cams, png.vtk)
  for _ = 1, opt.runs do
    for _, c in ipairs(CONFIGS) do table.insert(runs[c.name], run(cmds[c.name], name .. " " .. c.name)) end
  end

  local ref = assert(lodcast.reference(vol, {camera = cams[1], tf = lodcast.tf(d.tf), step = opt.step,
                                             width = opt.size, height = opt.size}))
  assert(ref:save(opt.out .. "/" .. name .. "-reference.png"))
  print(string.format("\n%s: %dx%dx%d, spacing %g x %g x %g mm, values %g..%g; reference %.0f ms", name,
    vol.dims[1], vol.dims[2], vol.dims[3], vol.spacing[1], vol.spacing[2], vol.spacing[3], vol.range[1],
    vol.range[2], ref.stats.ms.total))
  print(string.format("%-20s %9s %7s %10s %8s %8s  %s", "config", "ms/frame", "x VTK", "reduction", "mean dE",
    "p99 dE", "target"))
  local function m(c, k)
    local xs = {}
    for i, r in ipairs(runs[c]) do xs[i] = r[k] or 1 end -- VTK has no reduction: all data, 1:1
    return median(xs)
  end
  for _, c in ipairs(CONFIGS) do
    local img = assert(lodcast.image.load(png[c.name]))
    local de = lodcast.diff(img, ref).de76
    img:close()
    local ms = m(c.name, "median")
    local extra = c.nb and string.format(" (ii/nb %.2f)", ms / m(c.nb, "median")) or ""
    print(string.format("%-20s %9.1f %6.2fx %8.2f:1 %8.2f %8.2f  %s%s", c.label, ms, ms / m("vtk", "median"),
      m(c.name, "reduction"), de.mean, de.p99, c.target, extra))
  end
  ref:close()
  vol:close()
end
os.execute("rm -rf " .. q(work))
