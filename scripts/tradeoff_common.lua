-- What scripts/tradeoff.lua (LOD policies) and scripts/tradeoff_settings.lua
-- (renderer settings) share, so that both measure the same scenes: the
-- datasets with their cameras and TFs, the argument parser and the opening of
-- a dataset (docs/TRADEOFF.md).
--
--   local common = dofile(lodcast.files.dirname(arg[0]) .. "/tradeoff_common.lua")

local format = string.format
local files = lodcast.files
local common = {}
local measure = dofile(files.dirname(arg[0]) .. "/measure.lua")

local script_dir = files.dirname(arg[0])
common.repo = script_dir == "scripts" and "." or script_dir:match("^(.*)/scripts$") or script_dir .. "/.."
local repo = common.repo


common.DATASETS = {
  ["ct-chest"] = {
    input = repo .. "/samples/data/ct-chest-256x256x133-u8/LIDC2.mha",
    tf = "ct-skin-bone",
    tf_text = "preset ct-skin-bone",
    -- As samples/levels.lua: from the front (LPS: -y; +z is the head), a little
    -- to the left and above.
    camera = function(c)
      return lodcast.camera{eye = {c[1] + 300, c[2] - 820, c[3] + 160}, target = c, up = {0, 0, 1}, fov = 28}
    end,
    camera_text = "eye = centre + (300, -820, 160) mm (LPS), target = centre, up = (0, 0, 1), fov 28",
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
common.DATASET_ORDER = {"ct-chest", "bonsai"}

-- Option value parsers: the option's value, or nil when the text is bad.
function common.integer_in(lo, hi)
  return function(v)
    local n = math.tointeger(tonumber(v))
    return n and n >= lo and n <= hi and n or nil
  end
end
function common.positive(v) return tonumber(v) and tonumber(v) > 0 and tonumber(v) or nil end
function common.nonempty(v) return v ~= "" and v or nil end

-- Parses args: --KEY=VALUE for each parsers[KEY] (into opt), -h, and dataset
-- names (all of them when none is given); on anything else exits 2 with
-- "NAME: what\nUSAGE".
function common.parse_args(args, name, usage, opt, parsers)
  local function fail(msg)
    io.stderr:write(format("%s: %s\n%s\n", name, msg, usage))
    os.exit(2)
  end
  local wanted = {}
  for _, a in ipairs(args) do
    local key, value = a:match("^%-%-(%w+)=(.*)$")
    local v = key and parsers[key] and parsers[key](value)
    if v ~= nil then
      opt[key] = v
    elseif a == "-h" or a == "--help" then
      print(usage)
      os.exit(0)
    elseif a:sub(1, 1) == "-" then
      fail("bad option " .. a)
    elseif not common.DATASETS[a] then
      fail(format("unknown dataset %s (%s)", a, table.concat(common.DATASET_ORDER, ", ")))
    else
      wanted[#wanted + 1] = a
    end
  end
  if #wanted == 0 then wanted = common.DATASET_ORDER end
  return wanted
end

-- Preprocesses dataset `name` afresh into OUT/NAME.lcv (about a second, so the
-- bricks always come from the current preprocessor) and opens it. Returns the
-- volume, the dataset's camera for it and the MB (2^20 bytes) of every block at L0.
function common.open_dataset(name, out)
  local d = common.DATASETS[name]
  local brick = out .. "/" .. name .. ".lcv"
  print(format("preprocessing %s -> %s", d.input, brick))
  assert(lodcast.preprocess{input = d.input, output = brick, quiet = true})
  local vol = assert(lodcast.open(brick))
  local camera = d.camera((measure.centre_radius(vol)))
  -- fixed L0 culls nothing, so these are the bytes of the whole volume
  local full = lodcast.select(vol, {camera = camera, tf = d.tf, policy = "fixed", level = 0})
  return vol, camera, full.bytes / 1048576
end

common.median = measure.median

return common
