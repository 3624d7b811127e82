-- make bench-stream: streaming at scale (docs/STREAMING.md).
--
--   lodcast scripts/bench_stream.lua --lodcast=BIN --evict=EVICT --dir=DIR
--       [--frames=240] [--size=512] [--runs=3] [--cache=512] [--budget=256] [--step=1]
--       [--volumes=bonsai8,bonsai8-b64,chest4] [--orbit=5000]
--
-- Makes the test volumes on disk under DIR once (gen:upscale:8 of the bonsai, 2048^3
-- u8 = 8 GiB, in 32^3 and in 64^3 blocks; gen:upscale:4 of the bundled chest), then for each a
-- keyframed fly-through into the volume, a stop, and out again, with the view policy
-- under a budget: complete and progressive modes, with and without prefetch, and the
-- same frames fully in-core (a cache that holds everything, warmed by one pass) as the
-- baseline. Each configuration runs as its own process, the configurations alternate,
-- and figures are medians over --runs; peak RSS is the process's VmHWM. One more
-- complete run starts with the file dropped from the page cache (cold). Last, a long
-- orbit of the bundled chest with a cache smaller than it checks RSS and frame time
-- for drift.
local measure = dofile(lodcast.files.dirname(arg[0]) .. "/measure.lua")
local median = measure.median
local opt = {frames = 240, size = 512, runs = 3, cache = 512, budget = 256, step = 1,
             volumes = "bonsai8,bonsai8-b64,chest4",
             orbit = 5000, ahead = 4, hold = 12}
for _, a in ipairs(arg) do
  local k, v = a:match("^%-%-([%w_]+)=(.*)$")
  if not k then error("bench_stream: bad argument " .. a, 0) end
  opt[k] = tonumber(v) or v
end

local function quantile(list, q)
  local s = {table.unpack(list)}
  table.sort(s)
  return s[math.max(1, math.ceil(q * #s))] or 0
end

-- A size in MB from /proc/self/status ("VmHWM": peak RSS, "VmRSS": RSS now).
local function status_mb(field)
  local f = io.open("/proc/self/status")
  local text = f and f:read("a") or ""
  if f then f:close() end
  return (tonumber(text:match(field .. ":%s*(%d+)")) or 0) / 1024
end


local BONSAI_TF = {{0.00, 0, 0, 0, 0}, {0.12, 0.2, 0.5, 0.1, 0}, {0.25, 0.3, 0.7, 0.2, 0.1},
                   {0.45, 0.7, 0.5, 0.3, 0.5}, {1.00, 1, 1, 1, 0.9}}
-- The 8 GiB bonsai in 32^3 blocks (262,144 of them) and in 64^3 blocks (32,768: an
-- eighth of the per-block tables and metadata).
local VOLUMES = {
  bonsai8 = {input = "gen:upscale:8:tests/data/bonsai-256-u8/bonsai.nii.gz", block = 32, tf = BONSAI_TF},
  ["bonsai8-b64"] = {input = "gen:upscale:8:tests/data/bonsai-256-u8/bonsai.nii.gz", block = 64, tf = BONSAI_TF},
  chest4 = {input = "gen:upscale:4:samples/data/ct-chest-256x256x133-u8/LIDC2.mha", block = 16, tf = "ct-skin-bone"},
}

-- The fly-through: from outside, into the middle, a stop of `hold` frames, out again.
local function flight(vol)
  local c, r = measure.centre_radius(vol)
  local function at(d, lift) return {c[1] + 0.3 * d, c[2] - d, c[3] + lift * d} end
  local inbound = lodcast.path.keyframes{
    {eye = at(2.6 * r, 0.4), target = c, up = {0, 0, 1}, fov = 35},
    {eye = at(1.4 * r, 0.2), target = c, up = {0, 0, 1}, fov = 35},
    {eye = at(0.35 * r, 0.05), target = c, up = {0, 0, 1}, fov = 40},
  }
  local half = (opt.frames - opt.hold) // 2
  local cams = inbound:sample(half)
  for _ = 1, opt.hold do cams[#cams + 1] = cams[half] end
  for i = half, 1, -1 do
    if #cams < opt.frames then cams[#cams + 1] = cams[i] end
  end
  return cams, half
end

-- One configuration, in this process: prints one RESULT line.
local function run_child(config, file, tfspec)
  local vol = assert(lodcast.open(file))
  local cams, stop = flight(vol)
  local tf = type(tfspec) == "string" and tfspec or lodcast.tf(tfspec)
  local incore = config == "incore"
  local r = assert(lodcast.renderer{width = opt.size, height = opt.size, mode = config:match("progressive") or "complete",
                                    cache_mb = incore and 1 << 20 or opt.cache})
  local lod = {policy = "view", budget_mb = opt.budget}
  local function frame(i)
    local o = {camera = cams[i], tf = tf, step = opt.step, lod = lod}
    if config:match("prefetch") then
      local ahead = {}
      for k = 1, opt.ahead do ahead[k] = cams[i + k] end
      o.prefetch = ahead
    end
    return r:render(vol, o)
  end
  if incore then
    for i = 1, #cams do frame(i):close() end
  end
  local ms, read, hits, misses, waits, recover, compacted, rebuilt = {}, 0, 0, 0, {}, 0, 0, 0
  for i = 1, #cams do
    local img = assert(frame(i))
    local st = img.stats
    ms[i], read = st.ms.total, read + st.stream.bytes_read
    hits, misses = hits + st.stream.cache_hits, misses + st.stream.cache_misses
    waits[i] = st.stream.ms_wait_io
    compacted = compacted + (st.atlas_compacted and 1 or 0)
    rebuilt = rebuilt + (st.atlas_rebuilt and i > 1 and 1 or 0)
    if i > stop and i <= stop + opt.hold and st.stream.wanted_fraction < 1 then recover = i - stop end
    img:close()
  end
  local waited = 0
  for _, w in ipairs(waits) do waited = waited + (w > 0.5 and 1 or 0) end
  print(string.format("RESULT median=%.1f p95=%.1f max=%.1f mb_read=%.2f hit=%.4f wait=%.2f waited=%d recover=%d "
    .. "compacted=%d rebuilt=%d rss=%.0f", median(ms), quantile(ms, 0.95), quantile(ms, 1), read / #cams / 1048576,
    hits / math.max(1, hits + misses), median(waits), waited, recover, compacted, rebuilt, status_mb("VmHWM")))
end

-- The long orbit, in this process.
local function run_orbit(file)
  local vol = assert(lodcast.open(file))
  local c, r = measure.centre_radius(vol)
  local cams = lodcast.path.orbit{frames = 240, radius = 2.5 * r, target = c, elevation = 20}
  local ren = assert(lodcast.renderer{width = 128, height = 128, cache_mb = 2})
  local ms, rss_at, rss_max = {}, 0, 0
  for i = 1, opt.orbit do
    local img = assert(ren:render(vol, {camera = cams[(i - 1) % #cams + 1], tf = "ct-skin-bone",
                                        lod = {policy = "view", budget_mb = 4}}))
    ms[i] = img.stats.ms.total
    img:close()
    if i % 50 == 0 then collectgarbage() end
    if i == 500 then rss_at = status_mb("VmRSS") end
    if i > 500 then rss_max = math.max(rss_max, status_mb("VmRSS")) end
  end
  local early, late = {}, {}
  for i = 501, math.min(1000, opt.orbit) do early[#early + 1] = ms[i] end
  for i = math.max(1, opt.orbit - 499), opt.orbit do late[#late + 1] = ms[i] end
  print(string.format("RESULT rss500=%.1f rssmax=%.1f early=%.2f late=%.2f", rss_at, rss_max, median(early), median(late)))
end

if opt.child then
  if opt.child == "orbit" then run_orbit(opt.volume) else run_child(opt.child, opt.volume, VOLUMES[opt.name].tf) end
  return
end

-- ---- the driver ----
local lc = opt.lodcast or "build/lodcast"
local q = lodcast.files.shell_quote
assert(os.execute("mkdir -p " .. q(opt.dir)))

local function child(args)
  local cmd = q(lc) .. " " .. q(arg[0])
  for k, v in pairs(args) do cmd = cmd .. " " .. q("--" .. k .. "=" .. tostring(v)) end
  for _, k in ipairs{"frames", "size", "cache", "budget", "step", "orbit", "ahead", "hold"} do
    cmd = cmd .. " --" .. k .. "=" .. tostring(opt[k])
  end
  local p = assert(io.popen(cmd))
  local out = p:read("a")
  p:close()
  local line = out:match("RESULT ([^\n]*)")
  if not line then error("bench_stream: " .. (args.child or "?") .. " printed no result:\n" .. out, 0) end
  local r = {}
  for k, v in line:gmatch("([%w_]+)=([%d%.%-]+)") do r[k] = tonumber(v) end
  return r
end

print(string.format("lodcast streaming benchmark: %dx%d, %d frames (stop of %d), view policy, budget %d MB, "
  .. "cache %d MB, step %g, prefetch %d frames ahead; medians of %d runs, configurations alternating",
  opt.size, opt.size, opt.frames, opt.hold, opt.budget, opt.cache, opt.step, opt.ahead, opt.runs))
local CONFIGS = {"incore", "complete", "complete+prefetch", "progressive", "progressive+prefetch"}
for name in tostring(opt.volumes):gmatch("[^,]+") do
  local v = VOLUMES[name] or error("bench_stream: unknown volume " .. name, 0)
  local file = string.format("%s/%s.lcv", opt.dir, name)
  if not io.open(file) then
    print("preparing " .. v.input .. " -> " .. file)
    assert(lodcast.preprocess{input = v.input, output = file, block = v.block})
  end
  local info = assert(lodcast.open(file))
  print(string.format("\n%s: %dx%dx%d, %d blocks of %d^3, %.2f GiB of voxels", name, info.dims[1], info.dims[2],
    info.dims[3], info.nblocks, info.block, info.dims[1] * info.dims[2] * info.dims[3] / 2 ^ 30))
  info:close()
  local runs = {}
  for _ = 1, opt.runs do
    for _, c in ipairs(CONFIGS) do
      runs[c] = runs[c] or {}
      table.insert(runs[c], child{child = c, volume = file, name = name})
    end
  end
  local evict = opt.evict and os.execute(q(opt.evict) .. " " .. q(file))
  local cold = evict and child{child = "complete", volume = file, name = name}
  print(string.format("%-22s %9s %8s %8s %10s %8s %9s %7s %8s %9s %8s %8s", "mode", "median ms", "p95 ms", "max ms",
    "MB read/f", "hit rate", "wait ms/f", "waited", "recover", "compacted", "rebuilt", "peak MB"))
  local function row(label, list)
    local function m(k)
      local xs = {}
      for i, r in ipairs(list) do xs[i] = r[k] end
      return median(xs)
    end
    -- Counts are medians too: an even number of runs may give a half.
    print(string.format("%-22s %9.1f %8.1f %8.1f %10.2f %8.4f %9.2f %7g %8g %9g %8g %8.0f", label, m("median"),
      m("p95"), m("max"), m("mb_read"), m("hit"), m("wait"), m("waited"), m("recover"), m("compacted"), m("rebuilt"),
      m("rss")))
    return m("median")
  end
  local base = row("in-core", runs.incore)
  for _, c in ipairs(CONFIGS) do
    if c ~= "incore" then
      local med = row(c, runs[c])
      print(string.format("%-22s %.2fx the in-core median", "", med / base))
    end
  end
  if cold then row("complete, cold start", {cold}) end
  print(string.format("RSS target: cache %d + budget %d + 256 MB = %d MB", opt.cache, opt.budget,
    opt.cache + opt.budget + 256))
end

if opt.orbit > 0 then
  local file = opt.dir .. "/chest.lcv"
  if not io.open(file) then
    assert(lodcast.preprocess{input = "samples/data/ct-chest-256x256x133-u8/LIDC2.mha", output = file, quiet = true})
  end
  local o = child{child = "orbit", volume = file, name = "chest"}
  print(string.format("\norbit of %d frames (chest, 128x128, 2 MB cache): RSS %.1f MB at frame 500, at most %.1f MB "
    .. "after (%+.2f %%); median ms frames 501-1000 %.2f, last 500 %.2f", opt.orbit, o.rss500, o.rssmax,
    100 * (o.rssmax - o.rss500) / o.rss500, o.early, o.late))
end
