-- Plot primitives shared by scripts/tradeoff.lua and scripts/tradeoff_settings.lua:
-- lines, markers, legends, axes and ticks drawn on lodcast images with the
-- built-in 5x7 font.
--
--   local plot = dofile(lodcast.files.dirname(arg[0]) .. "/tradeoff_plot.lua")

local format = string.format
local plot = {}

plot.WHITE, plot.BLACK = {1, 1, 1}, {0, 0, 0}
plot.GRID, plot.GUIDE, plot.AXIS_TEXT = {0.88, 0.88, 0.88}, {0.65, 0.65, 0.65}, {0.15, 0.15, 0.15}
plot.ORANGE, plot.BLUE = {0.90, 0.45, 0.00}, {0.10, 0.35, 0.90}
plot.GREEN, plot.PURPLE = {0.10, 0.60, 0.15}, {0.65, 0.10, 0.70}
local WHITE, GUIDE, BLACK, AXIS_TEXT = plot.WHITE, plot.GUIDE, plot.BLACK, plot.AXIS_TEXT

-- The font's advance and height at scale 1.
local ADVANCE, GLYPH_H = 6, 7
plot.GLYPH_H = GLYPH_H
function plot.text_w(s, scale) return #s * ADVANCE * scale - scale end

-- Two pixels wide, so lines stay visible next to the markers.
function plot.thick_line(img, x0, y0, x1, y1, c)
  img:line(x0, y0, x1, y1, c)
  if math.abs(x1 - x0) >= math.abs(y1 - y0) then img:line(x0, y0 + 1, x1, y1 + 1, c)
  else img:line(x0 + 1, y0, x1 + 1, y1, c) end
end
local thick_line = plot.thick_line

-- A dashed segment: dash pixels on, gap off, continuing the pattern from
-- phase (pixels already walked); returns the new phase.
function plot.dashed_line(img, x0, y0, x1, y1, c, phase, dash, gap)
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

-- A square (default) or diamond marker of half-width r (3 by default),
-- filled or hollow (white inside, a two-pixel outline).
function plot.marker(img, x, y, c, filled, shape, r)
  r = r or 3
  if shape == "diamond" then
    r = r + 1 -- a diamond of the square's half-width looks smaller
    for dy = -r, r do
      local w = r - math.abs(dy)
      img:line(x - w, y + dy, x + w, y + dy, filled and c or WHITE)
    end
    if not filled then
      -- thick_line doubles these edges downwards: the lower two start a pixel up
      thick_line(img, x - r, y, x, y - r, c)
      thick_line(img, x, y - r, x + r, y, c)
      thick_line(img, x + r, y - 1, x, y + r - 1, c)
      thick_line(img, x, y + r - 1, x - r, y - 1, c)
    end
  elseif filled then
    img:fill(x - r, y - r, 2 * r + 1, 2 * r + 1, c)
  else
    img:fill(x - r, y - r, 2 * r + 1, 2 * r + 1, WHITE)
    for d = 0, 1 do
      img:line(x - r + d, y - r, x - r + d, y + r, c)
      img:line(x + r - d, y - r, x + r - d, y + r, c)
      img:line(x - r, y - r + d, x + r, y - r + d, c)
      img:line(x - r, y + r - d, x + r, y + r - d, c)
    end
  end
end

local function box(img, x, y, w, h, c)
  img:line(x, y, x + w, y, c)
  img:line(x, y + h, x + w, y + h, c)
  img:line(x, y, x, y + h, c)
  img:line(x + w, y, x + w, y + h, c)
end

-- Legend entries, one line each: {label=, colour=, line="solid"|"dashed"|nil,
-- marker=true|false, filled=, shape=, r=} draws the line sample and/or the
-- marker, then the label.
local LEGEND_ROW = 18
function plot.legend_size(entries)
  local chars = 0
  for _, e in ipairs(entries) do chars = math.max(chars, #e.label) end
  return 54 + plot.text_w(string.rep("x", chars), 2) + 10, #entries * LEGEND_ROW + 10
end

function plot.legend(img, entries, x, y)
  local w, h = plot.legend_size(entries)
  img:fill(x, y, w, h, WHITE)
  box(img, x, y, w, h, GUIDE)
  for i, e in ipairs(entries) do
    local cy = y + 5 + (i - 1) * LEGEND_ROW + LEGEND_ROW // 2
    if e.line == "solid" then thick_line(img, x + 8, cy, x + 44, cy, e.colour)
    elseif e.line == "dashed" then plot.dashed_line(img, x + 8, cy, x + 44, cy, e.colour, 0, 6, 4) end
    if e.marker ~= false then plot.marker(img, x + 26, cy, e.colour, e.filled, e.shape, e.r) end
    img:text(x + 54, cy - GLYPH_H, e.label, 2, AXIS_TEXT)
  end
end

-- Of the corners {x, y} for a w x h legend, the one that hides the fewest
-- pixels of the curves (lists of {x, y}: their points weigh 20, the segments
-- between consecutive points 1 per sampled pixel).
function plot.best_corner(corners, curves, w, h)
  local best, best_hidden
  for _, c in ipairs(corners) do
    local hidden = 0
    local function inside(x, y) return x >= c[1] - 4 and x <= c[1] + w + 4 and y >= c[2] - 4 and y <= c[2] + h + 4 end
    for _, pts in ipairs(curves) do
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
  return best
end

-- A "nice" step for about n ticks over [0, hi].
function plot.nice_step(hi, n)
  local raw = hi / n
  local mag = 10 ^ math.floor(math.log(raw, 10))
  for _, m in ipairs{1, 2, 2.5, 5, 10} do
    if raw <= m * mag then return m * mag end
  end
  return 10 * mag
end

function plot.tick_text(v)
  if v == math.floor(v) then return format("%d", v) end
  return (format("%.4f", v):gsub("0+$", ""))
end

-- The 1-2-5 values of each decade within [lo, hi], for a log axis.
function plot.log_ticks(lo, hi)
  local ticks = {}
  for e = math.floor(math.log(lo, 10)), math.ceil(math.log(hi, 10)) do
    for _, m in ipairs{1, 2, 5} do
      local v = m * 10 ^ e
      if v >= lo * (1 - 1e-9) and v <= hi * (1 + 1e-9) then ticks[#ticks + 1] = v end
    end
  end
  return ticks
end

-- The plot area's grid lines, ticks and tick labels. area = {left, top, w, h};
-- xticks and yticks are lists of {pixel, label}.
function plot.axes(img, area, xticks, yticks)
  local left, top, pw, ph = area[1], area[2], area[3], area[4]
  for _, t in ipairs(xticks) do
    img:line(t[1], top, t[1], top + ph, plot.GRID)
    img:line(t[1], top + ph, t[1], top + ph + 5, BLACK)
    img:text(t[1] - plot.text_w(t[2], 2) // 2, top + ph + 10, t[2], 2, AXIS_TEXT)
  end
  for _, t in ipairs(yticks) do
    img:line(left, t[1], left + pw, t[1], plot.GRID)
    img:line(left - 5, t[1], left, t[1], BLACK)
    img:text(left - 10 - plot.text_w(t[2], 2), t[1] - GLYPH_H, t[2], 2, AXIS_TEXT)
  end
end

-- The plot area's frame: drawn last, over the curves that reach the edges.
function plot.frame(img, area)
  box(img, area[1], area[2], area[3], area[4], BLACK)
end

return plot
