-- make bench-ceiling: lodcast's ray caster against its ceiling, a plain C loop
-- that takes the same samples (scripts/bench_ceiling.c).
--
--   lodcast scripts/bench_ceiling.lua --lodcast=BIN --ceiling=BIN [--before=BIN]
--       [--frames=12] [--size=512] [--threads=CPUS] [--dir=DIR]
--
-- For each dataset, an orbit of --frames cameras at L0 with NB sampling, step 0.5.
-- Per frame lodcast (scripts/bench_ceiling_frame.lua) and the C loop each run as a
-- process of their own, one after the other and first in turn, so load on the machine
-- falls on both alike. Per dataset it prints both loops' samples over the orbit (they
-- should agree: same rays, same empty cells skipped, same early termination), the
-- median over frames of each one's Msamples/s (samples over the time of the ray loop:
-- lodcast's img.stats.ms.render), lodcast's fraction of the C loop's rate (the target
-- is 1 or more), and the largest mean Delta E (CIE76) between the two images of one
-- frame, which shows they compute the same thing. With --before, a second lodcast
-- (an older build, with its own kernels) takes its turn in every frame too, and gets
-- a row of its own (dataset name with "<"), so a change is measured in one run.
-- With --dir the brick files and the images are kept there; otherwise they go to a
-- temporary folder removed at the end.
local opt = {frames = 12, size = 512, threads = 0}
for _, a in ipairs(arg) do
  local k, v = a:match("^%-%-([%w_]+)=(.*)$")
  if not k then error("bench_ceiling: bad argument " .. a, 0) end
  opt[k] = tonumber(v) or v
end
assert(opt.lodcast and opt.ceiling, "bench_ceiling: --lodcast= and --ceiling= are required")
local measure = dofile(lodcast.files.dirname(arg[0]) .. "/measure.lua")
local median = measure.median
local q = lodcast.files.shell_quote

local function capture(cmd)
  local p = assert(io.popen(cmd))
  local out = p:read("a")
  if not p:close() then error("bench_ceiling: failed: " .. cmd, 0) end
  return out
end

if opt.threads < 1 then opt.threads = tonumber(capture("nproc")) end
local work = opt.dir or string.format("%s/lodcast-bench-ceiling-%d", os.getenv("TMPDIR") or "/tmp", os.time())
lodcast.files.mkdir(work)

-- Numbers as a comma-separated list, exactly (both programs parse it).
local function list(values)
  local s = {}
  for i, v in ipairs(values) do s[i] = string.format("%.17g", v) end
  return table.concat(s, ",")
end

local datasets = {
  {name = "ct-chest", input = "samples/data/ct-chest-256x256x133-u8/LIDC2.mha",
   tf = lodcast.tf.preset("ct-skin-bone").points},
  {name = "bonsai", input = "tests/data/bonsai-256-u8/bonsai.nii.gz",
   tf = {{0.00, 0, 0, 0, 0}, {0.12, 0.2, 0.5, 0.1, 0}, {0.25, 0.3, 0.7, 0.2, 0.1},
         {0.45, 0.7, 0.5, 0.3, 0.5}, {1.00, 1, 1, 1, 0.9}}},
}

-- One frame as the arguments both programs take.
local function frame_args(file, tf, cam, png)
  local flat = {}
  for _, p in ipairs(tf) do table.move(p, 1, 5, #flat + 1, flat) end
  return string.format("%s --tf=%s --eye=%s --target=%s --up=%s --fov=%.17g --size=%d --png=%s", q(file), list(flat),
    list(cam.eye), list(cam.target), list(cam.up), cam.fov, opt.size, q(png))
end

-- Runs one side's process: its samples and ray-loop milliseconds.
local function run(cmd)
  local out = capture(cmd)
  local samples, ms = out:match('"samples": (%d+), "ms_render": ([%d.]+)')
  if not samples then error("bench_ceiling: no result from " .. cmd .. ":\n" .. out, 0) end
  return tonumber(samples), tonumber(ms)
end

-- Brick files and cameras first, so preprocessing messages stay out of the table.
for _, d in ipairs(datasets) do
  d.file = work .. "/" .. d.name .. ".lcv"
  local vol = lodcast.files.prepped(d.input, d.file)
  local centre, radius = measure.centre_radius(vol)
  vol:close()
  d.cams = lodcast.path.orbit{frames = opt.frames, radius = 2.6 * radius, elevation = 20, target = centre}
end

local probe = assert(lodcast.renderer{width = 1, height = 1})
print(string.format("lodcast against the C loop: %dx%d, orbit of %d frames, L0, nb, step 0.5, ERT 0.99",
  opt.size, opt.size, opt.frames))
print(string.format("lodcast: %s; C loop: %d threads, -O3 -march=native -ffast-math", probe.device, opt.threads))
probe:close()
print(string.format("%-9s %14s %14s %9s %11s %11s %9s %9s %10s %9s", "dataset", "samples lc", "samples C",
  "max diff", "lc ms", "C ms", "lc Ms/s", "C Ms/s", "lc / C", "max dE76"))
local frame_script = " " .. q(lodcast.files.dirname(arg[0]) .. "/bench_ceiling_frame.lua")
local order = opt.before and {"lc", "c", "before"} or {"lc", "c"}
for _, d in ipairs(datasets) do
  local side = {
    lc = {cmd = q(opt.lodcast) .. frame_script, samples = 0, ms = {}, rate = {}},
    c = {cmd = q(opt.ceiling) .. " --threads=" .. opt.threads, samples = 0, ms = {}, rate = {}},
    before = opt.before and {cmd = q(opt.before) .. frame_script, samples = 0, ms = {}, rate = {}},
  }
  local max_diff, max_de = 0, 0
  for i, cam in ipairs(d.cams) do
    local frame = {}
    for turn = 0, #order - 1 do -- each side first in turn
      local name = order[(i + turn - 1) % #order + 1]
      local s = side[name]
      local png = string.format("%s/%s-%02d-%s.png", work, d.name, i, name)
      local samples, ms = run(s.cmd .. " " .. frame_args(d.file, d.tf, cam, png))
      s.samples = s.samples + samples
      s.ms[i], s.rate[i] = ms, samples / ms / 1000
      frame[name] = {samples = samples, png = png}
    end
    max_diff = math.max(max_diff, math.abs(frame.lc.samples - frame.c.samples) / math.max(frame.c.samples, 1))
    local diff = capture(string.format("%s diff %s %s --json", q(opt.lodcast), q(frame.lc.png), q(frame.c.png)))
    max_de = math.max(max_de, assert(tonumber(diff:match('"de76": {"mean": ([^,]+)'))))
  end
  local lc_rate, c_rate = median(side.lc.rate), median(side.c.rate)
  print(string.format("%-9s %14d %14d %8.3f%% %11.1f %11.1f %9.1f %9.1f %10.2f %9.4f", d.name, side.lc.samples,
    side.c.samples, 100 * max_diff, median(side.lc.ms), median(side.c.ms), lc_rate, c_rate, lc_rate / c_rate, max_de))
  if opt.before then
    local b = side.before
    local rate = median(b.rate)
    print(string.format("%-9s %14d %14d %9s %11.1f %11.1f %9.1f %9.1f %10.2f %9s", "<" .. d.name, b.samples,
      side.c.samples, "", median(b.ms), median(side.c.ms), rate, c_rate, rate / c_rate, ""))
  end
end
print("samples: over the orbit; max diff: the largest per-frame difference; ms and Ms/s: medians over frames")
if not opt.dir then os.execute("rm -rf " .. q(work)) end
