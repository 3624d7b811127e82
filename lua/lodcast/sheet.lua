-- lodcast.sheet: a labelled contact sheet of images, as one new lodcast image.
--
--   sheet{images = {img, ...},        -- lodcast images, any sizes
--         labels = {"...", ...},      -- optional; labels[i] goes with images[i]
--         columns = N,                -- default ceil(sqrt(#images)), at most #images
--         gap = 8,                    -- pixels between cells and around the sheet
--         background = {0.1, 0.1, 0.1},
--         label_scale = 2,            -- font scale (the font is 5x7 pixels)
--         label_color = {0.92, 0.92, 0.92},
--         label_position = "below",   -- or "over": drawn on the image, top left
--         title = "..."}              -- optional line above the cells
--
-- Cells are as large as the largest image, images are centred in them and laid
-- out row by row. A label is split at "\n" and word-wrapped to the cell width;
-- every cell gets as many label lines as the longest label, so the grid stays
-- regular. Misuse raises an error that names the option or the entry.
--
-- Sizes: width = columns * cell_w + (columns + 1) * gap; height = rows * (cell_h
-- + strip) + (rows + 1) * gap (+ the title's lines and a gap), where strip is
-- max(gap // 2, scale) + the label lines' height when labels are below.

local lodcast = require "lodcast"

local format = string.format

-- The built-in font (src/font.h): glyphs 5x7, 6 pixels advance per character.
local GLYPH_H, ADVANCE = 7, 6
-- Pixels between label lines, per unit of scale.
local LEADING = 3
local MAX_SIDE = 8192

local OPTIONS = {"images", "labels", "columns", "gap", "background", "label_scale", "label_color",
                 "label_position", "title"}

local function is_image(v)
  local mt = getmetatable(v)
  return type(v) == "userdata" and type(mt) == "table" and mt.__name == "lodcast.Image"
end

-- Each check returns the value, or nil and a message that the public function
-- prefixes with "sheet: " and raises at its caller's level.

local function check_integer(v, name, default, lo, hi)
  if v == nil then return default end
  local i = math.type(v) and math.tointeger(v)
  if not i or i < lo or i > hi then
    return nil, format("%s must be an integer in %d..%d (got %s)", name, lo, hi, tostring(v))
  end
  return i
end

local function check_color(v, name, default)
  if v == nil then return default end
  if type(v) ~= "table" then return nil, format("%s must be {r, g, b} (got %s)", name, type(v)) end
  for i = 1, 3 do
    local c = v[i]
    if type(c) ~= "number" or not (c >= 0 and c <= 1) then
      return nil, format("%s[%d] must be a number in [0, 1] (got %s)", name, i, tostring(c))
    end
  end
  return {v[1], v[2], v[3]}
end

-- Appends line to lines, wrapped to at most `chars` characters: at the last
-- space that fits, else hard in the middle of a long word. A line that fits
-- is kept as written, spacing and all (for aligned columns of figures).
local function wrap_line(line, chars, lines)
  if #line <= chars then
    lines[#lines + 1] = line
    return
  end
  local current = ""
  for word in line:gmatch("%S+") do
    local candidate = current == "" and word or current .. " " .. word
    if #candidate <= chars then
      current = candidate
    else
      if current ~= "" then lines[#lines + 1] = current end
      while #word > chars do
        lines[#lines + 1] = word:sub(1, chars)
        word = word:sub(chars + 1)
      end
      current = word
    end
  end
  lines[#lines + 1] = current
end

-- The lines of text, split at "\n" and each wrapped to `chars` characters.
local function wrap(text, chars)
  local lines = {}
  for line in (text .. "\n"):gmatch("(.-)\n") do wrap_line(line, chars, lines) end
  return lines
end

-- true when every key of t is an index 1..n; nil and why otherwise.
local function check_list(t, name, n)
  for k in pairs(t) do
    if math.type(k) ~= "integer" or k < 1 or k > n then
      return nil, format("%s has a key %s outside 1..%d", name, tostring(k), n)
    end
  end
  return true
end

local function read_images(images)
  if type(images) ~= "table" then return nil, format("images must be a list of images (got %s)", type(images)) end
  local n = #images
  if n == 0 then return nil, "images is empty (needs at least one image)" end
  local ok, err = check_list(images, "images", n)
  if not ok then return nil, err end
  for i = 1, n do
    if not is_image(images[i]) then
      return nil, format("images[%d] is not a lodcast image (got %s)", i, type(images[i]))
    end
  end
  return images
end

-- labels[i] as strings (numbers are turned into strings), holes allowed.
local function read_labels(labels, n)
  if labels == nil then return {} end
  if type(labels) ~= "table" then return nil, format("labels must be a list of strings (got %s)", type(labels)) end
  local ok, err = check_list(labels, "labels (one per image)", n)
  if not ok then return nil, err end
  local out = {}
  for i, v in pairs(labels) do
    if type(v) ~= "string" and type(v) ~= "number" then
      return nil, format("labels[%d] must be a string (got %s)", i, type(v))
    end
    out[i] = tostring(v)
  end
  return out
end

local function read_options(opts)
  local o, err = {}, nil
  o.images, err = read_images(opts.images)
  if not o.images then return nil, err end
  o.n = #o.images
  o.labels, err = read_labels(opts.labels, o.n)
  if not o.labels then return nil, err end
  o.columns, err = check_integer(opts.columns, "columns", math.ceil(math.sqrt(o.n)), 1, MAX_SIDE)
  if not o.columns then return nil, err end
  o.columns = math.min(o.columns, o.n)
  o.gap, err = check_integer(opts.gap, "gap", 8, 0, 1024)
  if not o.gap then return nil, err end
  o.scale, err = check_integer(opts.label_scale, "label_scale", 2, 1, 16)
  if not o.scale then return nil, err end
  o.background, err = check_color(opts.background, "background", {0.1, 0.1, 0.1})
  if not o.background then return nil, err end
  o.label_color, err = check_color(opts.label_color, "label_color", {0.92, 0.92, 0.92})
  if not o.label_color then return nil, err end
  o.position = opts.label_position == nil and "below" or opts.label_position
  if o.position ~= "below" and o.position ~= "over" then
    return nil, format("label_position must be \"below\" or \"over\" (got %s)", tostring(opts.label_position))
  end
  if opts.title ~= nil and type(opts.title) ~= "string" then
    return nil, format("title must be a string (got %s)", type(opts.title))
  end
  o.title = opts.title
  return o
end

local function draw_lines(img, lines, x, y, scale, color)
  local line_h = (GLYPH_H + LEADING) * scale
  for i, line in ipairs(lines) do img:text(x, y + (i - 1) * line_h, line, scale, color) end
end

-- Characters of the font at scale that fit in width pixels (at least 1).
local function chars_in(width, scale)
  return math.max(1, (width + scale) // (ADVANCE * scale))
end

local function lines_height(count, scale)
  if count == 0 then return 0 end
  return count * (GLYPH_H + LEADING) * scale - LEADING * scale
end

return function(opts)
  if type(opts) ~= "table" then error("sheet: expected a table of options", 2) end
  lodcast.check_options(opts, OPTIONS, "sheet", 2)
  local o, err = read_options(opts)
  if not o then error("sheet: " .. err, 2) end
  local cell_w, cell_h = 0, 0
  for _, img in ipairs(o.images) do
    cell_w, cell_h = math.max(cell_w, img.width), math.max(cell_h, img.height)
  end
  local scale, gap = o.scale, o.gap
  local wrapped, label_lines = {}, 0
  for i, img in ipairs(o.images) do
    if o.labels[i] then
      -- Below, a label has the cell's width; over, the image's own.
      wrapped[i] = wrap(o.labels[i], chars_in(o.position == "below" and cell_w or img.width - 2 * scale, scale))
      label_lines = math.max(label_lines, #wrapped[i])
    end
  end
  -- Below the image, a label strip of label_lines lines, half a gap from it.
  local strip, label_pad = 0, math.max(gap // 2, scale)
  if o.position == "below" and label_lines > 0 then strip = label_pad + lines_height(label_lines, scale) end
  local inner_w = o.columns * cell_w + (o.columns - 1) * gap
  local title_lines = o.title and wrap(o.title, chars_in(inner_w, scale)) or {}
  local title_h = #title_lines > 0 and lines_height(#title_lines, scale) + gap or 0
  local rows = (o.n + o.columns - 1) // o.columns
  local width = o.columns * cell_w + (o.columns + 1) * gap
  local height = title_h + rows * (cell_h + strip) + (rows + 1) * gap
  if width > MAX_SIDE or height > MAX_SIDE then
    error(format("sheet: the sheet would be %dx%d pixels, over the %dx%d limit (fewer or smaller images, or other columns)",
                 width, height, MAX_SIDE, MAX_SIDE), 2)
  end
  local out = lodcast.image.new(width, height, o.background)
  draw_lines(out, title_lines, gap, gap, scale, o.label_color)
  for i, img in ipairs(o.images) do
    local col, row = (i - 1) % o.columns, (i - 1) // o.columns
    local x0 = gap + col * (cell_w + gap)
    local y0 = gap + title_h + row * (cell_h + strip + gap)
    out:blit(img, x0 + (cell_w - img.width) // 2, y0 + (cell_h - img.height) // 2)
    local lines = wrapped[i]
    if lines then
      if o.position == "below" then
        draw_lines(out, lines, x0, y0 + cell_h + label_pad, scale, o.label_color)
      else
        -- Over the image: a black shadow one font pixel down and right keeps
        -- light text legible on light parts of the image.
        local ix, iy = x0 + (cell_w - img.width) // 2 + scale, y0 + (cell_h - img.height) // 2 + scale
        draw_lines(out, lines, ix + scale, iy + scale, scale, {0, 0, 0})
        draw_lines(out, lines, ix, iy, scale, o.label_color)
      end
    end
  end
  return out
end
