-- make tradeoff: image error against data reduction for each level-of-detail
-- policy (the thesis's figures 5.6 and 5.7).
--
--   lodcast scripts/tradeoff.lua [DATASET...] [--size=N] [--step=S] [--out=DIR] [--lodcast=BIN]
--
-- DATASET is ct-chest (the bundled CT, samples/data) or bonsai (tests/data);
-- both by default. For each dataset, with a fixed camera and TF, the script
-- sweeps the threshold of the tf, view and hybrid policies and the budget_mb of
-- hybrid at threshold 0 ("budget"), each with nb and ii sampling; it renders
-- every point (SIZE x SIZE, default 256, step S voxels, default 0.5) and
-- compares it with ONE CPU reference image of the same view (L0, trilinear,
-- double precision): mean, 99th percentile and max of the CIE76 Delta E per
-- pixel. It writes, in DIR (default out/tradeoff):
--
--   DATASET.lcv             the brick file (preprocessed afresh each run)
--   DATASET.csv             one row per point: policy, sampling, threshold,
--                           budget_mb, data_reduction, blocks_L0..blocks_Lmax,
--                           culled, de76_mean, de76_p99, de76_max, render_ms,
--                           select_ms
--   DATASET.md              the same rows as markdown tables, and mean Delta E
--                           interpolated at 4:1 and 8:1 per series
--   DATASET_tradeoff.png    mean (left) and p99 (right) Delta E against data
--                           reduction, log x, one series per policy + sampling
--   DATASET_heatmaps.png    renders and Delta E heat maps (from `lodcast diff
--                           --heatmap`) of each policy, ii, near 8:1 and 32:1
--
-- data_reduction is full-resolution bytes over the selection's bytes, culled
-- blocks counting zero (thesis table 5.4); render_ms is the kernel time
-- (img.stats.ms.render: no upload, no readback), select_ms the selection's
-- (img.stats.lod.ms), each the faster of two renders of the point.
-- Interpolation between measured points is linear in mean Delta E against log
-- data reduction.

local format = string.format

-- ---- options ----

local USAGE = "usage: lodcast scripts/tradeoff.lua [ct-chest] [bonsai] [--size=N] [--step=S] [--out=DIR] [--lodcast=BIN]"
local opt = {size = 256, step = 0.5, out = "out/tradeoff"}
local wanted = {}
for _, a in ipairs(arg) do
  local key, value = a:match("^%-%-(%w+)=(.*)$")
  if key == "size" and math.tointeger(tonumber(value)) and tonumber(value) >= 16 and tonumber(value) <= 4096 then
    opt.size = math.tointeger(tonumber(value))
  elseif key == "step" and tonumber(value) and tonumber(value) > 0 then
    opt.step = tonumber(value)
  elseif key == "out" and value ~= "" then
    opt.out = value
  elseif key == "lodcast" and value ~= "" then
    opt.lodcast = value
  elseif a == "-h" or a == "--help" then
    print(USAGE)
    os.exit(0)
  elseif a:sub(1, 1) == "-" then
    io.stderr:write("tradeoff: bad option " .. a .. "\n" .. USAGE .. "\n")
    os.exit(2)
  else
    wanted[#wanted + 1] = a
  end
end
if #wanted == 0 then wanted = {"ct-chest", "bonsai"} end

local files = lodcast.files
local shell_quote, exists = files.shell_quote, files.exists
local script_dir = files.dirname(arg[0])
local repo = script_dir == "scripts" and "." or script_dir:match("^(.*)/scripts$") or script_dir .. "/.."

-- The lodcast binary for `lodcast diff`: --lodcast=, $LODCAST, the running
-- executable (Linux), else build/lodcast.
local function find_lodcast()
  if opt.lodcast then return opt.lodcast end
  local env = os.getenv("LODCAST")
  if env and env ~= "" then return env end
  local p = io.popen("readlink /proc/$PPID/exe 2>/dev/null")
  if p then
    local exe = p:read("l")
    p:close()
    if exe and exe:match("lodcast$") and exists(exe) then return exe end
  end
  return repo .. "/build/lodcast"
end

-- ---- datasets: camera, TF and the sweeps ----

local function centre_of(vol)
  local c = {}
  for i = 1, 3 do c[i] = vol.dims[i] * vol.spacing[i] / 2 end
  return c
end

local DATASETS = {
  ["ct-chest"] = {
    input = repo .. "/samples/data/ct-chest-256x256x133-u8/LIDC2.mha",
    tf = "ct-skin-bone",
    tf_text = "preset ct-skin-bone",
    -- As samples/levels.lua: from the front (+y; -z is the head), a little to
    -- the side and above.
    camera = function(c)
      return lodcast.camera{eye = {c[1] + 300, c[2] + 820, c[3] - 160}, target = c, up = {0, 0, -1}, fov = 28}
    end,
    camera_text = "eye = centre + (300, 820, -160) mm, target = centre, up = (0, 0, -1), fov 28",
  },
  bonsai = {
    input = repo .. "/tests/data/bonsai-256-u8/bonsai.nii.gz",
    -- The TF of scripts/bench_render.lua: green leaves, light pot.
    tf = lodcast.tf{{0.00, 0, 0, 0, 0}, {0.12, 0.2, 0.5, 0.1, 0}, {0.25, 0.3, 0.7, 0.2, 0.1},
                    {0.45, 0.7, 0.5, 0.3, 0.5}, {1.00, 1, 1, 1, 0.9}},
    tf_text = "{0, 0,0,0, 0} {0.12, 0.2,0.5,0.1, 0} {0.25, 0.3,0.7,0.2, 0.1} {0.45, 0.7,0.5,0.3, 0.5} {1, 1,1,1, 0.9}",
    -- +z is up; from the side (+y, a little +x) and above.
    camera = function(c)
      return lodcast.camera{eye = {c[1] + 250, c[2] + 520, c[3] + 160}, target = c, up = {0, 0, 1}, fov = 30}
    end,
    camera_text = "eye = centre + (250, 520, 160) mm, target = centre, up = (0, 0, 1), fov 30",
  },
}

-- Thresholds chosen with lodcast.select so that each policy runs from its
-- finest selection to 50:1 or more on both datasets (at 256x256; the view
-- policy's pixels scale with the image size). tf and hybrid cull the blocks
-- the TF makes transparent, so their finest point is already about 3:1.
local SWEEPS = {
  {policy = "tf", thresholds = {0, 1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 3e-4, 5e-4, 7e-4, 1e-3, 1.5e-3, 2e-3, 3e-3, 4e-3, 5e-3}},
  {policy = "view", thresholds = {1, 2, 2.5, 3, 3.5, 4, 4.5, 5, 5.5, 6, 7, 8, 9, 10, 12, 14}},
  {policy = "hybrid", thresholds = {0, 1e-5, 3e-5, 1e-4, 2e-4, 3e-4, 5e-4, 1e-3, 1.5e-3, 2e-3, 3e-3, 5e-3, 7e-3,
                                    1e-2, 1.5e-2, 2e-2}},
  -- budget_mb = (full-resolution MB) / R for these R; hybrid at threshold 0.
  {policy = "budget", reductions = {3, 4, 5, 6, 8, 10, 12, 16, 24, 32, 48, 64}},
}
local SAMPLINGS = {"nb", "ii"}
local POLICIES = {"tf", "view", "hybrid", "budget"}

-- ---- plotting ----

local WHITE, BLACK = {1, 1, 1}, {0, 0, 0}
local GRID, GUIDE, AXIS_TEXT = {0.88, 0.88, 0.88}, {0.65, 0.65, 0.65}, {0.15, 0.15, 0.15}
local COLOURS = {tf = {0.90, 0.45, 0.00}, view = {0.10, 0.35, 0.90}, hybrid = {0.10, 0.60, 0.15},
                 budget = {0.65, 0.10, 0.70}}

local ADVANCE, GLYPH_H = 6, 7
local function text_w(s, scale) return #s * ADVANCE * scale - scale end

local function thick_line(img, x0, y0, x1, y1, c)
  img:line(x0, y0, x1, y1, c)
  if math.abs(x1 - x0) >= math.abs(y1 - y0) then img:line(x0, y0 + 1, x1, y1 + 1, c)
  else img:line(x0 + 1, y0, x1 + 1, y1, c) end
end

-- A dashed segment: dash pixels on, gap off, continuing the pattern from
-- phase (pixels already walked); returns the new phase.
local function dashed_line(img, x0, y0, x1, y1, c, phase, dash, gap)
  local len = math.sqrt((x1 - x0) ^ 2 + (y1 - y0) ^ 2)
  local period = dash + gap
  local s = 0
  while s < len do
    local p = (phase + s) % period
    local e = p < dash and math.min(len, s + dash - p) or math.min(len, s + period - p)
    if p < dash then
      local ax, ay = x0 + (x1 - x0) * s / len, y0 + (y1 - y0) * s / len
      local bx, by = x0 + (x1 - x0) * e / len, y0 + (y1 - y0) * e / len
      thick_line(img, math.floor(ax + 0.5), math.floor(ay + 0.5), math.floor(bx + 0.5), math.floor(by + 0.5), c)
    end
    s = e
  end
  return phase + len
end

local function marker(img, x, y, c, filled)
  if filled then
    img:fill(x - 3, y - 3, 7, 7, c)
  else
    img:fill(x - 3, y - 3, 7, 7, WHITE)
    for d = 0, 1 do
      img:line(x - 3 + d, y - 3, x - 3 + d, y + 3, c)
      img:line(x + 3 - d, y - 3, x + 3 - d, y + 3, c)
      img:line(x - 3, y - 3 + d, x + 3, y - 3 + d, c)
      img:line(x - 3, y + 3 - d, x + 3, y + 3 - d, c)
    end
  end
end

-- Legend entries, one line each: the series' line and marker, then its name.
local LEGEND_ROW = 18
local function legend_size(series)
  local chars = 0
  for _, s in ipairs(series) do chars = math.max(chars, #(s.policy .. " " .. s.sampling)) end
  return 54 + text_w(string.rep("x", chars), 2) + 10, #series * LEGEND_ROW + 10
end

local function legend(img, series, x, y)
  local w, h = legend_size(series)
  img:fill(x, y, w, h, WHITE)
  img:line(x, y, x + w, y, GUIDE)
  img:line(x, y + h, x + w, y + h, GUIDE)
  img:line(x, y, x, y + h, GUIDE)
  img:line(x + w, y, x + w, y + h, GUIDE)
  for i, s in ipairs(series) do
    local cy = y + 5 + (i - 1) * LEGEND_ROW + LEGEND_ROW // 2
    local c = COLOURS[s.policy]
    if s.sampling == "ii" then thick_line(img, x + 8, cy, x + 44, cy, c)
    else dashed_line(img, x + 8, cy, x + 44, cy, c, 0, 6, 4) end
    marker(img, x + 26, cy, c, s.sampling == "ii")
    img:text(x + 54, cy - GLYPH_H, s.policy .. " " .. s.sampling, 2, AXIS_TEXT)
  end
end

-- A "nice" step for about n ticks over [0, hi].
local function nice_step(hi, n)
  local raw = hi / n
  local mag = 10 ^ math.floor(math.log(raw, 10))
  for _, m in ipairs{1, 2, 2.5, 5, 10} do
    if raw <= m * mag then return m * mag end
  end
  return 10 * mag
end

local function tick_text(v)
  if v == math.floor(v) then return format("%d", v) end
  return (format("%.2f", v):gsub("0+$", ""))
end

-- One panel: metric (a row field) against data reduction, log2 x from 1:1 to
-- xmax:1, linear y from 0. series: list of {policy, sampling, rows}.
local function plot_panel(series, metric, ylabel, title, xmax, w, h)
  local img = lodcast.image.new(w, h, WHITE)
  local left, right, top, bottom = 70, 40, 70, 76
  local pw, ph = w - left - right, h - top - bottom
  local ymax = 0
  for _, s in ipairs(series) do
    for _, r in ipairs(s.rows) do
      if r.data_reduction <= xmax then ymax = math.max(ymax, r[metric]) end
    end
  end
  local ystep = nice_step(math.max(ymax, 1e-3), 6)
  ymax = math.max(ystep, math.ceil(ymax / ystep - 1e-9) * ystep)
  local lx = math.log(xmax, 2)
  local function px(r) return left + math.floor(pw * math.log(math.max(r, 1), 2) / lx + 0.5) end
  local function py(v) return top + ph - math.floor(ph * v / ymax + 0.5) end
  -- grid and ticks: x at powers of two, y at a nice step
  for e = 0, math.floor(lx + 1e-9) do
    local x = px(2 ^ e)
    img:line(x, top, x, top + ph, GRID)
    img:line(x, top + ph, x, top + ph + 5, BLACK)
    local label = format("%d:1", 2 ^ e)
    img:text(x - text_w(label, 2) // 2, top + ph + 10, label, 2, AXIS_TEXT)
  end
  local k = 0
  while k * ystep <= ymax + 1e-9 do
    local v = k * ystep
    local y = py(v)
    img:line(left, y, left + pw, y, GRID)
    img:line(left - 5, y, left, y, BLACK)
    local label = tick_text(v)
    img:text(left - 10 - text_w(label, 2), y - GLYPH_H, label, 2, AXIS_TEXT)
    k = k + 1
  end
  -- dotted guides at 4:1 and 8:1
  for _, g in ipairs{4, 8} do
    if g <= xmax then
      local x = px(g)
      for y = top, top + ph, 6 do img:line(x, y, x, math.min(y + 2, top + ph), GUIDE) end
    end
  end
  -- series: nb dashed with hollow markers, ii solid with filled ones
  local all_pts = {}
  for _, s in ipairs(series) do
    local c = COLOURS[s.policy]
    local pts = {}
    for _, r in ipairs(s.rows) do
      if r.data_reduction <= xmax * 1.0001 then pts[#pts + 1] = {px(r.data_reduction), py(r[metric])} end
    end
    all_pts[#all_pts + 1] = pts
    local phase = 0
    for i = 2, #pts do
      local a, b = pts[i - 1], pts[i]
      if s.sampling == "ii" then thick_line(img, a[1], a[2], b[1], b[2], c)
      else phase = dashed_line(img, a[1], a[2], b[1], b[2], c, phase, 6, 4) end
    end
    for _, p in ipairs(pts) do marker(img, p[1], p[2], c, s.sampling == "ii") end
  end
  -- frame, axis labels (the y label above its axis), title
  img:line(left, top, left, top + ph, BLACK)
  img:line(left, top + ph, left + pw, top + ph, BLACK)
  img:line(left, top, left + pw, top, BLACK)
  img:line(left + pw, top, left + pw, top + ph, BLACK)
  local xl = "data reduction (full / selected bytes), log scale"
  img:text(left + (pw - text_w(xl, 2)) // 2, top + ph + 34, xl, 2, AXIS_TEXT)
  local xl2 = "grey dotted lines: 4:1 and 8:1;  solid, filled: ii;  dashed, hollow: nb"
  img:text(left + (pw - text_w(xl2, 1)) // 2, top + ph + 58, xl2, 1, GUIDE)
  img:text(left - 50, top - 24, ylabel, 2, AXIS_TEXT)
  img:text(left + (pw - text_w(title, 2)) // 2, 12, title, 2, BLACK)
  -- the legend in the corner of the plot that hides the fewest curve pixels
  local lw, lh = legend_size(series)
  local corners = {{left + pw - lw - 10, top + ph - lh - 10}, {left + 10, top + 10},
                   {left + pw - lw - 10, top + 10}, {left + 10, top + ph - lh - 10}}
  local best, best_hidden
  for _, c in ipairs(corners) do
    local hidden = 0
    local function inside(x, y) return x >= c[1] - 4 and x <= c[1] + lw + 4 and y >= c[2] - 4 and y <= c[2] + lh + 4 end
    for _, pts in ipairs(all_pts) do
      for i = 1, #pts do
        if inside(pts[i][1], pts[i][2]) then hidden = hidden + 20 end
        if i > 1 then
          for k = 1, 40 do
            local t = k / 41
            if inside(pts[i - 1][1] + t * (pts[i][1] - pts[i - 1][1]), pts[i - 1][2] + t * (pts[i][2] - pts[i - 1][2])) then
              hidden = hidden + 1
            end
          end
        end
      end
    end
    if not best_hidden or hidden < best_hidden then best, best_hidden = c, hidden end
  end
  legend(img, series, best[1], best[2])
  return img
end

local function write_plot(path, name, series, xmax)
  local w, h = 760, 560
  local mean_img = plot_panel(series, "de76_mean", "mean Delta E (CIE76)", name .. ": mean Delta E", xmax, w, h)
  local p99_img = plot_panel(series, "de76_p99", "p99 Delta E (CIE76)", name .. ": 99th percentile Delta E", xmax, w, h)
  local sheet = lodcast.image.new(2 * w, h, WHITE)
  sheet:blit(mean_img, 0, 0)
  sheet:blit(p99_img, w, 0)
  assert(sheet:save(path))
end

-- ---- measuring ----

local function levels_text(r, nlevels)
  local t = {}
  for k = 0, nlevels - 1 do t[#t + 1] = tostring(r.blocks[k]) end
  return table.concat(t, "/")
end

-- Mean Delta E at reduction target, linear in log reduction between the
-- measured points around it (rows sorted by reduction); nil outside them.
local function interpolate(rows, target, metric)
  local sorted = {}
  for _, r in ipairs(rows) do sorted[#sorted + 1] = r end
  table.sort(sorted, function(a, b) return a.data_reduction < b.data_reduction end)
  for i = 1, #sorted - 1 do
    local a, b = sorted[i], sorted[i + 1]
    if a.data_reduction <= target and target <= b.data_reduction then
      if b.data_reduction == a.data_reduction then return math.min(a[metric], b[metric]) end
      local t = (math.log(target) - math.log(a.data_reduction)) / (math.log(b.data_reduction) - math.log(a.data_reduction))
      return a[metric] + t * (b[metric] - a[metric])
    end
  end
  if #sorted > 0 and sorted[1].data_reduction == target then return sorted[1][metric] end
  return nil
end

local function run_dataset(name, lodcast_bin)
  local d = DATASETS[name]
  local out = opt.out
  local brick = out .. "/" .. name .. ".lcv"
  -- made afresh every run (it takes about a second), so the bricks always come
  -- from the current preprocessor
  print(format("preprocessing %s -> %s", d.input, brick))
  assert(lodcast.preprocess{input = d.input, output = brick, quiet = true})
  local vol = assert(lodcast.open(brick))
  local centre = centre_of(vol)
  local camera = d.camera(centre)
  local size, step = opt.size, opt.step
  local base = {camera = camera, tf = d.tf, step = step}
  local full_mb = 0
  do
    local s = lodcast.select(vol, {camera = camera, tf = d.tf, width = size, height = size, policy = "fixed", level = 0})
    full_mb = s.bytes / 1048576 -- every block at L0 (fixed L0 culls nothing)
  end

  print(format("== %s: %dx%dx%d voxels, %d blocks of %d^3, %d levels; %dx%d, step %g; full resolution %.2f MB",
               name, vol.dims[1], vol.dims[2], vol.dims[3], vol.nblocks, vol.block, vol.nlevels, size, size, step, full_mb))
  local ref = assert(lodcast.reference(vol, {camera = camera, tf = d.tf, step = step, width = size, height = size}))
  print(format("reference (CPU, L0, double precision): %.0f ms", ref.stats.ms.total))
  local tmp = out .. "/tmp-" .. name
  assert(os.execute("mkdir -p " .. shell_quote(tmp)), "cannot create " .. tmp)
  local ref_png = tmp .. "/reference.png"
  assert(ref:save(ref_png))

  local renderer = assert(lodcast.renderer{width = size, height = size})
  print("device: " .. renderer.device)
  -- warm up: build both kernels before anything is timed
  for _, s in ipairs(SAMPLINGS) do
    renderer:render(vol, {camera = camera, tf = d.tf, step = step, sampling = s, level = vol.nlevels - 1})
  end

  local points = {}
  for _, sw in ipairs(SWEEPS) do
    for _, v in ipairs(sw.thresholds or sw.reductions) do
      for _, s in ipairs(SAMPLINGS) do
        if sw.policy == "budget" then
          points[#points + 1] = {policy = "budget", sampling = s, threshold = 0, budget_mb = full_mb / v,
                                 lod = {policy = "hybrid", threshold = 0, budget_mb = full_mb / v}}
        else
          points[#points + 1] = {policy = sw.policy, sampling = s, threshold = v,
                                 lod = {policy = sw.policy, threshold = v}}
        end
      end
    end
  end

  local rows, images = {}, {}
  local t_start = os.time()
  for i, p in ipairs(points) do
    local o = {camera = camera, tf = d.tf, step = step, sampling = p.sampling, lod = p.lod}
    local img = renderer:render(vol, o)
    -- timed twice, the faster kept: the machine may be shared
    local again = renderer:render(vol, o)
    local de = lodcast.diff(img, ref).de76
    local lod = img.stats.lod
    local r = {policy = p.policy, sampling = p.sampling, threshold = p.threshold, budget_mb = p.budget_mb,
               data_reduction = lod.data_reduction, blocks = {}, culled = lod.culled, de76_mean = de.mean,
               de76_p99 = de.p99, de76_max = de.max,
               render_ms = math.min(img.stats.ms.render, again.stats.ms.render),
               select_ms = math.min(lod.ms, again.stats.lod.ms)}
    for k = 0, vol.nlevels - 1 do r.blocks[k] = lod.blocks_per_level[k] or 0 end
    rows[#rows + 1] = r
    if p.sampling == "ii" then images[r] = img end
    io.write(format("[%3d/%d] %-8s %-6s %-2s %-11s %8.2f:1  L %-22s dE76 mean %6.3f p99 %6.2f max %6.2f  %6.1f ms\n",
                    i, #points, name, p.policy, p.sampling,
                    p.budget_mb and format("%.3f MB", p.budget_mb) or format("t=%g", p.threshold),
                    r.data_reduction, levels_text(r, vol.nlevels), de.mean, de.p99, de.max, r.render_ms))
    io.flush()
  end
  print(format("%d points in %d s", #points, os.time() - t_start))

  -- CSV
  local csv_path = out .. "/" .. name .. ".csv"
  local f = assert(io.open(csv_path, "w"))
  local header = {"policy", "sampling", "threshold", "budget_mb", "data_reduction"}
  for k = 0, vol.nlevels - 1 do header[#header + 1] = "blocks_L" .. k end
  for _, c in ipairs{"culled", "de76_mean", "de76_p99", "de76_max", "render_ms", "select_ms"} do header[#header + 1] = c end
  f:write(table.concat(header, ","), "\n")
  for _, r in ipairs(rows) do
    local fields = {r.policy, r.sampling, format("%g", r.threshold), r.budget_mb and format("%.4f", r.budget_mb) or "",
                    format("%.4f", r.data_reduction)}
    for k = 0, vol.nlevels - 1 do fields[#fields + 1] = tostring(r.blocks[k]) end
    for _, v in ipairs{tostring(r.culled), format("%.4f", r.de76_mean), format("%.4f", r.de76_p99),
                       format("%.4f", r.de76_max), format("%.2f", r.render_ms), format("%.3f", r.select_ms)} do
      fields[#fields + 1] = v
    end
    f:write(table.concat(fields, ","), "\n")
  end
  f:close()
  print("wrote " .. csv_path)

  -- series, sorted by reduction
  local series = {}
  for _, pol in ipairs(POLICIES) do
    for _, s in ipairs{"ii", "nb"} do
      local list = {}
      for _, r in ipairs(rows) do if r.policy == pol and r.sampling == s then list[#list + 1] = r end end
      table.sort(list, function(a, b) return a.data_reduction < b.data_reduction end)
      series[#series + 1] = {policy = pol, sampling = s, rows = list}
    end
  end

  -- plot: x to the measured range, at most 256:1
  local rmax = 1
  for _, r in ipairs(rows) do if r.data_reduction < math.huge then rmax = math.max(rmax, r.data_reduction) end end
  local xmax = 2 ^ math.min(8, math.ceil(math.log(rmax, 2) - 1e-9))
  local plot_path = out .. "/" .. name .. "_tradeoff.png"
  write_plot(plot_path, name, series, xmax)
  print("wrote " .. plot_path)

  -- heat maps: per policy, the ii point nearest (in log) to each target
  local TARGETS, HEAT_MAX = {8, 32}, 20
  local BG = {0.1, 0.1, 0.1}
  local function tile(lines)
    local t = lodcast.image.new(size, size, BG)
    local sc = size >= 192 and 2 or 1
    for i, line in ipairs(lines) do
      t:text(6 * sc, size // 2 - 10 * sc * #lines // 2 + (i - 1) * 10 * sc, line, sc, {0.92, 0.92, 0.92})
    end
    return t
  end
  local cells, labels = {}, {}
  local function add(img, label) cells[#cells + 1], labels[#labels + 1] = img, label end
  for ti, target in ipairs(TARGETS) do
    local row_r, row_h = {}, {}
    for _, pol in ipairs(POLICIES) do
      local best
      for _, r in ipairs(rows) do
        if r.policy == pol and r.sampling == "ii" and r.data_reduction < math.huge then
          if not best or math.abs(math.log(r.data_reduction / target)) < math.abs(math.log(best.data_reduction / target)) then
            best = r
          end
        end
      end
      local img = images[best]
      local a = format("%s/%s_%d.png", tmp, pol, target)
      local hm = format("%s/%s_%d_heat.png", tmp, pol, target)
      assert(img:save(a))
      local cmd = format("%s diff %s %s --heatmap %s --max %d > /dev/null", shell_quote(lodcast_bin), shell_quote(a),
                         shell_quote(ref_png), shell_quote(hm), HEAT_MAX)
      if not os.execute(cmd) then error("failed: " .. cmd, 0) end
      local what = pol == "budget" and format("budget %.2f MB", best.budget_mb) or format("%s t=%g", pol, best.threshold)
      row_r[#row_r + 1] = {img, format("%s\n%.1f:1  mean dE %.2f", what, best.data_reduction, best.de76_mean)}
      row_h[#row_h + 1] = {assert(lodcast.image.load(hm)), format("p99 %.1f  max %.1f", best.de76_p99, best.de76_max)}
    end
    if ti == 1 then add(ref, format("reference (CPU, L0)\nrenders near %d:1 ->", target))
    else add(tile{format("near %d:1", target), "", "renders (ii)"}, "") end
    for _, c in ipairs(row_r) do add(c[1], c[2]) end
    add(tile{format("near %d:1", target), "", "dE76 heat maps", format("(0..%d)", HEAT_MAX)}, "")
    for _, c in ipairs(row_h) do add(c[1], c[2]) end
  end
  local heat_path = out .. "/" .. name .. "_heatmaps.png"
  assert(lodcast.sheet{images = cells, labels = labels, columns = 1 + #POLICIES,
                       label_scale = size >= 192 and 2 or 1,
                       title = format("%s: renders (ii) near %d:1 and %d:1 and their CIE76 Delta E against the reference",
                                      name, TARGETS[1], TARGETS[2])}:save(heat_path))
  print("wrote " .. heat_path)

  -- markdown: interpolation and tables
  local md_path = out .. "/" .. name .. ".md"
  local m = assert(io.open(md_path, "w"))
  m:write(format("Mean CIE76 Delta E at 4:1 and 8:1 data reduction, interpolated (linear in log reduction):\n\n"))
  m:write("| policy | sampling | mean dE at 4:1 | mean dE at 8:1 |\n| --- | --- | ---: | ---: |\n")
  local best = {}
  for _, s in ipairs(series) do
    local v4, v8 = interpolate(s.rows, 4, "de76_mean"), interpolate(s.rows, 8, "de76_mean")
    m:write(format("| %s | %s | %s | %s |\n", s.policy, s.sampling, v4 and format("%.3f", v4) or "-",
                   v8 and format("%.3f", v8) or "-"))
    for target, v in pairs{[4] = v4, [8] = v8} do
      if v and (not best[target] or v < best[target].v) then best[target] = {v = v, s = s} end
    end
  end
  m:write("\n")
  for _, target in ipairs{4, 8} do
    local b = best[target]
    if b then
      local line = format("best at %d:1: %s %s, mean dE %.3f", target, b.s.policy, b.s.sampling, b.v)
      print(line)
      m:write("- " .. line .. "\n")
    end
  end
  m:write("\n")
  for _, s in ipairs(series) do
    m:write(format("%s, %s:\n\n", s.policy, s.sampling))
    local head = "| " .. (s.policy == "budget" and "budget MB" or "threshold") .. " | reduction |"
    local sep = "| ---: | ---: |"
    for k = 0, vol.nlevels - 1 do head, sep = head .. " L" .. k .. " |", sep .. " ---: |" end
    m:write(head .. " culled | dE mean | dE p99 | dE max | render ms | select ms |\n")
    m:write(sep .. " ---: | ---: | ---: | ---: | ---: | ---: |\n")
    for _, r in ipairs(s.rows) do
      local line = format("| %s | %.2f:1 |", s.policy == "budget" and format("%.3f", r.budget_mb) or format("%g", r.threshold),
                          r.data_reduction)
      for k = 0, vol.nlevels - 1 do line = line .. " " .. r.blocks[k] .. " |" end
      m:write(line .. format(" %d | %.3f | %.2f | %.2f | %.1f | %.2f |\n", r.culled, r.de76_mean, r.de76_p99,
                             r.de76_max, r.render_ms, r.select_ms))
    end
    m:write("\n")
  end
  m:close()
  print("wrote " .. md_path)
  os.execute("rm -rf " .. shell_quote(tmp))
  vol:close()
end

for _, name in ipairs(wanted) do
  if not DATASETS[name] then
    io.stderr:write(format("tradeoff: unknown dataset %s (ct-chest, bonsai)\n", name))
    os.exit(2)
  end
end
assert(os.execute("mkdir -p " .. shell_quote(opt.out)), "cannot create " .. opt.out)
local lodcast_bin = find_lodcast()
local t0 = os.time()
for _, name in ipairs(wanted) do run_dataset(name, lodcast_bin) end
print(format("done in %d s", os.time() - t0))
