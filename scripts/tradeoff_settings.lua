-- make tradeoff, second part: speed against accuracy over the renderer's
-- settings, with the Pareto front of frame time against mean Delta E.
--
--   lodcast scripts/tradeoff_settings.lua [DATASET...] [--runs=N] [--out=DIR]
--
-- DATASET is ct-chest or bonsai (both by default), each with the camera and TF
-- of scripts/tradeoff.lua. The settings are step (voxels), sampling (nb, ii),
-- adaptive (off, on), LOD (full: hybrid at threshold 0; R:1: that with
-- budget_mb = full-resolution MB / R, as the budget rows of tradeoff.lua) and
-- the image size. The full cross product would take too long on two CPU
-- cores, so the design is:
--
--   cross at 256x256: step 0.25, 0.5, 1, 2, 4 x nb, ii x adaptive off, on x
--                     full, 4:1, 8:1, 16:1 (80 settings)
--   at 512x512:       the base (lodcast's defaults: step 0.5, ii, adaptive off,
--                     full) and each factor changed alone from it: step 1, 2,
--                     4; nb; adaptive on; 8:1 (7 settings; the slowest, step
--                     0.25 and the other budgets, are left to the cross)
--
-- Every setting is rendered --runs times (default 3); frame ms is the median of
-- img.stats.ms.total (selection, upload, kernel, readback), kernel ms the median
-- of img.stats.ms.render. Delta E (CIE76: mean, p99, max per pixel) is against
-- the CPU reference of the same view at the same size (L0, trilinear, double
-- precision, step 0.5 as in tradeoff.lua). It writes, in DIR (default
-- out/tradeoff):
--
--   DATASET_settings.csv  one row per setting: size, step, sampling, adaptive,
--                         lod, budget_mb, data_reduction, frame_ms, kernel_ms,
--                         de76_mean, de76_p99, de76_max, front, front_512
--   DATASET_settings.md   the Pareto fronts and all settings as markdown tables
--                         (what docs/TRADEOFF.md pastes)
--   DATASET_pareto.png    frame ms against mean Delta E, log-log, every setting a
--                         point, the fronts drawn and their points numbered
--
-- front is 1 for the settings that no other setting beats in both frame ms and
-- mean Delta E; front_512 the same among the 512x512 settings alone (Delta E at
-- each size is against that size's reference, so a 256 image can beat a 512
-- one without showing what 512 shows).

local format = string.format
local files = lodcast.files
local common = dofile(files.dirname(arg[0]) .. "/tradeoff_common.lua")
local median = common.median
local plot = dofile(files.dirname(arg[0]) .. "/tradeoff_plot.lua")

local USAGE = "usage: lodcast scripts/tradeoff_settings.lua [ct-chest] [bonsai] [--runs=N] [--out=DIR]"
local opt = {runs = 3, out = "out/tradeoff"}
local wanted = common.parse_args(arg, "tradeoff_settings", USAGE, opt,
                                 {runs = common.integer_in(1, 100), out = common.nonempty})

local REF_STEP = 0.5
local STEPS = {0.25, 0.5, 1, 2, 4}
local SAMPLINGS = {"nb", "ii"}
local BUDGETS = {1, 4, 8, 16} -- R:1; 1 is "full", hybrid at threshold 0 with no budget
local BASE = {size = 512, step = 0.5, sampling = "ii", adaptive = false, budget = 1}
-- the 512x512 one-factor changes (a 512 render takes 3 to 5 times a 256 one)
local BASE_STEPS, BASE_BUDGETS = {1, 2, 4}, {8}

local function budget_text(b) return b == 1 and "full" or format("%d:1", b) end
local function setting_text(p)
  return format("%d step %g %s%s %s", p.size, p.step, p.sampling, p.adaptive and " adaptive" or "", budget_text(p.budget))
end

local function design()
  local points = {}
  -- grouped by LOD budget, so the atlas changes only when the budget does
  for _, b in ipairs(BUDGETS) do
    for _, s in ipairs(SAMPLINGS) do
      for _, ad in ipairs{false, true} do
        for _, st in ipairs(STEPS) do
          points[#points + 1] = {size = 256, step = st, sampling = s, adaptive = ad, budget = b}
        end
      end
    end
  end
  local function from_base(key, v)
    local p = {}
    for k, bv in pairs(BASE) do p[k] = bv end
    if key then p[key] = v end
    points[#points + 1] = p
  end
  from_base()
  for _, st in ipairs(BASE_STEPS) do from_base("step", st) end
  from_base("sampling", "nb")
  from_base("adaptive", true)
  for _, b in ipairs(BASE_BUDGETS) do from_base("budget", b) end
  return points
end

-- Marks key = true on the rows (of those for which keep(row) holds) that no
-- other such row beats in both frame ms and mean Delta E; returns them by ms.
local function pareto(rows, key, keep)
  local front = {}
  for _, a in ipairs(rows) do
    if keep(a) then
      local beaten = false
      for _, b in ipairs(rows) do
        if keep(b) and b.frame_ms <= a.frame_ms and b.de76_mean <= a.de76_mean
           and (b.frame_ms < a.frame_ms or b.de76_mean < a.de76_mean) then
          beaten = true
          break
        end
      end
      a[key] = not beaten
      if not beaten then front[#front + 1] = a end
    end
  end
  table.sort(front, function(a, b) return a.frame_ms < b.frame_ms end)
  return front
end

-- ---- the plot ----

local BUDGET_COLOURS = {[1] = plot.BLUE, [4] = plot.GREEN, [8] = plot.ORANGE, [16] = plot.PURPLE}
local DARK = {0.35, 0.35, 0.35}
local function marker_r(size) return size == 512 and 5 or 3 end

local function write_pareto(path, name, rows, front, front_512)
  local W, H = 1320, 700
  local left, top, pw, ph = 90, 60, 780, 540
  local area = {left, top, pw, ph}
  local img = lodcast.image.new(W, H, plot.WHITE)
  local xmin, xmax, ymin, ymax = math.huge, 0, math.huge, 0
  for _, r in ipairs(rows) do
    xmin, xmax = math.min(xmin, r.frame_ms), math.max(xmax, r.frame_ms)
    -- a Delta E of 0 sits on the bottom edge
    if r.de76_mean > 0 then ymin = math.min(ymin, r.de76_mean) end
    ymax = math.max(ymax, r.de76_mean)
  end
  -- log axes from the 1-2-5 value below the smallest to the one above the largest
  local function widen(lo, hi)
    local a, b
    for _, v in ipairs(plot.log_ticks(lo / 10, hi * 10)) do
      if v <= lo then a = v end
      if v >= hi and not b then b = v end
    end
    return a, b
  end
  xmin, xmax = widen(xmin, xmax)
  ymin, ymax = widen(ymin, ymax)
  local lx0, lx1, ly0, ly1 = math.log(xmin), math.log(xmax), math.log(ymin), math.log(ymax)
  local function px(v) return left + math.floor(pw * (math.log(v) - lx0) / (lx1 - lx0) + 0.5) end
  local function py(v) return top + ph - math.floor(ph * (math.log(math.max(v, ymin)) - ly0) / (ly1 - ly0) + 0.5) end
  local xticks, yticks = {}, {}
  for _, v in ipairs(plot.log_ticks(xmin, xmax)) do xticks[#xticks + 1] = {px(v), plot.tick_text(v)} end
  for _, v in ipairs(plot.log_ticks(ymin, ymax)) do yticks[#yticks + 1] = {py(v), plot.tick_text(v)} end
  plot.axes(img, area, xticks, yticks)

  -- the fronts under the markers, then every setting, then the front's numbers
  local function polyline(list, dashed)
    local phase = 0
    for i = 2, #list do
      local a, b = list[i - 1], list[i]
      local x0, y0, x1, y1 = px(a.frame_ms), py(a.de76_mean), px(b.frame_ms), py(b.de76_mean)
      if dashed then phase = plot.dashed_line(img, x0, y0, x1, y1, DARK, phase, 6, 4)
      else plot.thick_line(img, x0, y0, x1, y1, plot.BLACK) end
    end
  end
  polyline(front_512, true)
  polyline(front, false)
  for _, r in ipairs(rows) do
    plot.marker(img, px(r.frame_ms), py(r.de76_mean), BUDGET_COLOURS[r.budget], r.sampling == "ii",
                r.adaptive and "diamond" or nil, marker_r(r.size))
  end
  -- Each number beside its point, on the first side (lower left first: no
  -- setting lies below and left of a front point) that covers no marker and
  -- no number placed before, inside the plot area.
  local taken = {}
  for _, r in ipairs(rows) do
    local m = marker_r(r.size) + 2
    taken[#taken + 1] = {px(r.frame_ms) - m, py(r.de76_mean) - m, 2 * m, 2 * m}
  end
  local function free(x, y, w, h)
    if x < left + 2 or y < top + 2 or x + w > left + pw - 2 or y + h > top + ph - 2 then return false end
    for _, b in ipairs(taken) do
      if x < b[1] + b[3] + 2 and b[1] < x + w + 2 and y < b[2] + b[4] + 2 and b[2] < y + h + 2 then return false end
    end
    return true
  end
  local function number(list, prefix, colour)
    for i, r in ipairs(list) do
      local label = prefix .. i
      local w, h = plot.text_w(label, 2), plot.GLYPH_H * 2
      local x0, y0 = px(r.frame_ms), py(r.de76_mean)
      local at
      for k = 0, 3 do
        local below, above = y0 + 6 + k * (h + 2), y0 - h - 6 - k * (h + 2)
        for _, c in ipairs{{x0 - w - 6, below}, {x0 + 6, below}, {x0 - w - 6, above}, {x0 + 6, above}} do
          if not at and free(c[1], c[2], w, h) then at = c end
        end
      end
      at = at or {x0 + 6, y0 - h - 6}
      taken[#taken + 1] = {at[1], at[2], w, h}
      img:text(at[1], at[2], label, 2, colour)
    end
  end
  number(front, "", plot.BLACK)
  number(front_512, "b", DARK)
  plot.frame(img, area)

  local xl = "ms per frame (median of " .. opt.runs .. "), log scale"
  img:text(left + (pw - plot.text_w(xl, 2)) // 2, top + ph + 34, xl, 2, plot.AXIS_TEXT)
  img:text(left - 60, top - 26, "mean Delta E (CIE76), log scale", 2, plot.AXIS_TEXT)
  local title = name .. ": speed against accuracy over the renderer's settings"
  img:text(left + (pw - plot.text_w(title, 2)) // 2, 12, title, 2, plot.BLACK)

  -- right: what the markers say, then the fronts' settings by number
  local x = left + pw + 30
  local entries = {}
  for _, b in ipairs(BUDGETS) do
    entries[#entries + 1] = {label = "LOD " .. budget_text(b), colour = BUDGET_COLOURS[b], filled = true}
  end
  for _, e in ipairs{{label = "ii", filled = true}, {label = "nb", filled = false},
                     {label = "adaptive off", filled = true}, {label = "adaptive on", filled = true, shape = "diamond"},
                     {label = "256x256", filled = true}, {label = "512x512", filled = true, r = 5},
                     {label = "Pareto front, all", line = "solid", colour = plot.BLACK, marker = false},
                     {label = "front at 512 (bN)", line = "dashed", colour = DARK, marker = false}} do
    e.colour = e.colour or DARK
    entries[#entries + 1] = e
  end
  plot.legend(img, entries, x, top)
  local _, lh = plot.legend_size(entries)
  local y = top + lh + 16
  local function list_front(list, prefix, heading)
    img:text(x, y, heading, 1, plot.BLACK)
    y = y + 12
    for i, r in ipairs(list) do
      img:text(x, y, format("%-3s %-28s %7.1f ms  dE %.3f", prefix .. i, setting_text(r), r.frame_ms, r.de76_mean), 1,
               plot.AXIS_TEXT)
      y = y + 10
    end
    y = y + 8
  end
  list_front(front, "", "Pareto front, all settings (ms, mean dE):")
  list_front(front_512, "b", "front among the 512x512 settings:")
  assert(img:save(path))
end

-- ---- measuring ----

local function run_dataset(name)
  local d = common.DATASETS[name]
  local vol, camera, full_mb = common.open_dataset(name, opt.out)
  local points = design()
  print(format("== %s: %d settings, %d renders each; full resolution %.2f MB", name, #points, opt.runs, full_mb))
  local rows, device = {}, nil
  local t_start = os.time()
  for _, size in ipairs{256, 512} do
    local ref = assert(lodcast.reference(vol, {camera = camera, tf = d.tf, step = REF_STEP, width = size, height = size}))
    print(format("reference %dx%d (CPU, L0, double precision, step %g): %.0f ms", size, size, REF_STEP,
                 ref.stats.ms.total))
    local renderer <close> = assert(lodcast.renderer{width = size, height = size})
    device = renderer.device
    -- build the kernel before anything is timed
    assert(renderer:render(vol, {camera = camera, tf = d.tf, level = vol.nlevels - 1}))
    for i, p in ipairs(points) do
      if p.size == size then
        local lod = {policy = "hybrid", threshold = 0, budget_mb = p.budget > 1 and full_mb / p.budget or nil}
        local o = {camera = camera, tf = d.tf, step = p.step, sampling = p.sampling, adaptive = p.adaptive, lod = lod}
        local frame, kernel, img = {}, {}, nil
        for k = 1, opt.runs do
          if img then img:close() end
          img = assert(renderer:render(vol, o))
          frame[k], kernel[k] = img.stats.ms.total, img.stats.ms.render
        end
        local de = lodcast.diff(img, ref).de76
        local r = {data_reduction = img.stats.lod.data_reduction, budget_mb = lod.budget_mb,
                   frame_ms = median(frame), kernel_ms = median(kernel),
                   de76_mean = de.mean, de76_p99 = de.p99, de76_max = de.max}
        for k, v in pairs(p) do r[k] = v end
        img:close()
        rows[i] = r
        io.write(format("[%2d/%d] %-8s %-30s %7.2f:1  frame %7.1f ms (kernel %7.1f)  dE76 mean %6.3f p99 %6.2f\n",
                        i, #points, name, setting_text(p), r.data_reduction, r.frame_ms, r.kernel_ms, de.mean, de.p99))
        io.flush()
      end
    end
    ref:close()
  end
  print(format("%d settings in %d s", #points, os.time() - t_start))
  vol:close()

  local front = pareto(rows, "front", function() return true end)
  local front_512 = pareto(rows, "front_512", function(r) return r.size == 512 end)

  local base = opt.out .. "/" .. name
  local f = assert(io.open(base .. "_settings.csv", "w"))
  f:write("size,step,sampling,adaptive,lod,budget_mb,data_reduction,frame_ms,kernel_ms,de76_mean,de76_p99,de76_max,"
          .. "front,front_512\n")
  for _, r in ipairs(rows) do
    f:write(format("%d,%g,%s,%d,%s,%s,%.4f,%.2f,%.2f,%.4f,%.4f,%.4f,%d,%d\n", r.size, r.step, r.sampling,
                   r.adaptive and 1 or 0, budget_text(r.budget), r.budget_mb and format("%.4f", r.budget_mb) or "",
                   r.data_reduction, r.frame_ms, r.kernel_ms, r.de76_mean, r.de76_p99, r.de76_max,
                   r.front and 1 or 0, r.front_512 and 1 or 0))
  end
  f:close()
  print("wrote " .. base .. "_settings.csv")

  local m = assert(io.open(base .. "_settings.md", "w"))
  m:write(format("%s, measured %s on %s: frame ms the median of %d renders' img.stats.ms.total, kernel ms of "
                 .. "img.stats.ms.render; Delta E CIE76 against the CPU reference at the same size.\n\n",
                 name, os.date("!%Y-%m-%d %H:%M UTC"), device, opt.runs))
  local HEAD = "| size | step | sampling | adaptive | LOD | reduction | frame ms | kernel ms | dE mean | dE p99 |"
  local SEP = "| ---: | ---: | --- | --- | --- | ---: | ---: | ---: | ---: | ---: |"
  local function cells(r)
    return format("| %d | %g | %s | %s | %s | %.2f:1 | %.1f | %.1f | %.3f | %.2f |", r.size, r.step, r.sampling,
                  r.adaptive and "on" or "off", budget_text(r.budget), r.data_reduction, r.frame_ms, r.kernel_ms,
                  r.de76_mean, r.de76_p99)
  end
  for _, t in ipairs{{front, "", "Pareto front over all settings, by frame ms"},
                     {front_512, "b", "Pareto front among the 512x512 settings"}} do
    m:write(t[3] .. ":\n\n| # " .. HEAD .. "\n| ---: " .. SEP .. "\n")
    for i, r in ipairs(t[1]) do m:write(format("| %s%d ", t[2], i) .. cells(r) .. "\n") end
    m:write("\n")
  end
  m:write("All settings (front: on the front over all settings; b: on the 512x512 front):\n\n")
  m:write(HEAD .. " dE max | front |\n" .. SEP .. " ---: | --- |\n")
  for _, r in ipairs(rows) do
    local on = (r.front and "yes" or "") .. (r.front_512 and (r.front and ", b" or "b") or "")
    m:write(cells(r) .. format(" %.2f | %s |\n", r.de76_max, on))
  end
  m:close()
  print("wrote " .. base .. "_settings.md")

  write_pareto(base .. "_pareto.png", name, rows, front, front_512)
  print("wrote " .. base .. "_pareto.png")
end

files.mkdir(opt.out)
local t0 = os.time()
for _, name in ipairs(wanted) do run_dataset(name) end
print(format("done in %d s", os.time() - t0))
