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

local files = lodcast.files
local shell_quote, exists = files.shell_quote, files.exists
local common = dofile(files.dirname(arg[0]) .. "/tradeoff_common.lua")
local plot = dofile(files.dirname(arg[0]) .. "/tradeoff_plot.lua")
local DATASETS = common.DATASETS

-- ---- options ----

local USAGE = "usage: lodcast scripts/tradeoff.lua [ct-chest] [bonsai] [--size=N] [--step=S] [--out=DIR] [--lodcast=BIN]"
local opt = {size = 256, step = 0.5, out = "out/tradeoff"}
local wanted = common.parse_args(arg, "tradeoff", USAGE, opt, {size = common.integer_in(16, 4096),
                                 step = common.positive, out = common.nonempty, lodcast = common.nonempty})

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
  return common.repo .. "/build/lodcast"
end

-- ---- the sweeps (datasets, cameras and TFs: tradeoff_common.lua) ----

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

local WHITE, BLACK, GUIDE, AXIS_TEXT = plot.WHITE, plot.BLACK, plot.GUIDE, plot.AXIS_TEXT
local text_w = plot.text_w
local COLOURS = {tf = plot.ORANGE, view = plot.BLUE, hybrid = plot.GREEN, budget = plot.PURPLE}

-- nb dashed with hollow markers, ii solid with filled ones
local function legend_entries(series)
  local entries = {}
  for i, s in ipairs(series) do
    entries[i] = {label = s.policy .. " " .. s.sampling, colour = COLOURS[s.policy],
                  line = s.sampling == "ii" and "solid" or "dashed", filled = s.sampling == "ii"}
  end
  return entries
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
  local ystep = plot.nice_step(math.max(ymax, 1e-3), 6)
  ymax = math.max(ystep, math.ceil(ymax / ystep - 1e-9) * ystep)
  local lx = math.log(xmax, 2)
  local function px(r) return left + math.floor(pw * math.log(math.max(r, 1), 2) / lx + 0.5) end
  local function py(v) return top + ph - math.floor(ph * v / ymax + 0.5) end
  -- grid and ticks: x at powers of two, y at a nice step
  local area = {left, top, pw, ph}
  local xticks, yticks = {}, {}
  for e = 0, math.floor(lx + 1e-9) do xticks[#xticks + 1] = {px(2 ^ e), format("%d:1", 2 ^ e)} end
  for k = 0, math.floor(ymax / ystep + 1e-9) do yticks[#yticks + 1] = {py(k * ystep), plot.tick_text(k * ystep)} end
  plot.axes(img, area, xticks, yticks)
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
      if s.sampling == "ii" then plot.thick_line(img, a[1], a[2], b[1], b[2], c)
      else phase = plot.dashed_line(img, a[1], a[2], b[1], b[2], c, phase, 6, 4) end
    end
    for _, p in ipairs(pts) do plot.marker(img, p[1], p[2], c, s.sampling == "ii") end
  end
  -- frame, axis labels (the y label above its axis), title
  plot.frame(img, area)
  local xl = "data reduction (full / selected bytes), log scale"
  img:text(left + (pw - text_w(xl, 2)) // 2, top + ph + 34, xl, 2, AXIS_TEXT)
  local xl2 = "grey dotted lines: 4:1 and 8:1;  solid, filled: ii;  dashed, hollow: nb"
  img:text(left + (pw - text_w(xl2, 1)) // 2, top + ph + 58, xl2, 1, GUIDE)
  img:text(left - 50, top - 24, ylabel, 2, AXIS_TEXT)
  img:text(left + (pw - text_w(title, 2)) // 2, 12, title, 2, BLACK)
  -- the legend in the corner of the plot that hides the fewest curve pixels
  local entries = legend_entries(series)
  local lw, lh = plot.legend_size(entries)
  local corners = {{left + pw - lw - 10, top + ph - lh - 10}, {left + 10, top + 10},
                   {left + pw - lw - 10, top + 10}, {left + 10, top + ph - lh - 10}}
  local best = plot.best_corner(corners, all_pts, lw, lh)
  plot.legend(img, entries, best[1], best[2])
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
  local vol, camera, full_mb = common.open_dataset(name, out)
  local size, step = opt.size, opt.step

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

assert(os.execute("mkdir -p " .. shell_quote(opt.out)), "cannot create " .. opt.out)
local lodcast_bin = find_lodcast()
local t0 = os.time()
for _, name in ipairs(wanted) do run_dataset(name, lodcast_bin) end
print(format("done in %d s", os.time() - t0))
