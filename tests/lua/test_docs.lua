-- docs/LUA.md against the module: every public name the module has must be in
-- the document, and every name the document gives must exist. Run as
-- `lodcast tests/lua/test_docs.lua` from the repository root; prints "ok NAME" /
-- "FAIL NAME: why" and "N passed, N failed"; exits non-zero on a failure.
--
-- Names are read from code spans (`...`) of LUA.md:
--  - functions and tables of the module, methods and properties of each type
--    and of path objects must appear qualified: `lodcast.open`, `vol.nlevels`,
--    `r:render`, `p:at` (`.` or `:`);
--  - the options of each function (the list its "unknown option" error gives)
--    as `key` alone or `key=` / `key =` in a span;
--  - fields of returned tables (img.stats, selections, a policy's block and ctx,
--    lodcast.diff) as a word in a span.
-- In the other direction, each qualified name in a span that starts with
-- lodcast, vol, r, img, tf, cam, p or sel must exist (an all-capitals part such
-- as NAME is a placeholder).

local format = string.format

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect = harness.test, harness.expect

local DOC = lodcast.files.dirname(arg[0]) .. "/../../docs/LUA.md"
local HEAD = harness.data .. "/ct-head-64x64x93-i16/quarter.nhdr"
local TMP = harness.scratch("lua_docs")

local read_file = harness.read_file

-- The code spans of the document, and in them: each dotted chain ("a.b:c",
-- with ":" read as "."), every prefix of one ("a.b"), and every word.
local spans, chains, qualified, words = {}, {}, {}, {}
for span in read_file(DOC):gmatch("`([^`\n]+)`") do
  spans[#spans + 1] = span
  for chain in span:gmatch("[%a_][%w_]*[%.:][%w_%.:]*") do
    chain = chain:gsub(":", "."):gsub("%.+$", "")
    chains[#chains + 1] = chain
    local prefix
    for part in chain:gmatch("[^.]+") do
      prefix = prefix and prefix .. "." .. part or part
      qualified[prefix] = true
    end
  end
  for word in span:gmatch("[%a_][%w_]*") do words[word] = true end
end

-- An option is documented as a span of its own or as `key=` in one.
local function option_documented(key)
  for _, span in ipairs(spans) do
    if span == key or span:find("%f[%w_]" .. key .. "%s*=") then return true end
  end
  return false
end

-- Sorted string keys of t, without metamethod names.
local function names(t)
  local list = {}
  for k in pairs(t) do
    if type(k) == "string" and k:sub(1, 2) ~= "__" then list[#list + 1] = k end
  end
  table.sort(list)
  return list
end

-- Appends "WHAT: name" to `missing` for each name of list that is not documented.
local function find_missing(missing, list, documented, what)
  for _, name in ipairs(list) do
    if not documented(name) then missing[#missing + 1] = what .. ": " .. name end
  end
  return missing
end

local function expect_none(missing)
  expect(#missing == 0, "not in docs/LUA.md: %s", table.concat(missing, "; "))
end

-- The objects of every type, made once.
assert(lodcast.preprocess{input = HEAD, output = TMP .. "/head.lcv", quiet = true})
local vol = assert(lodcast.open(TMP .. "/head.lcv"))
local renderer = lodcast.renderer{width = 16, height = 16}
local camera = lodcast.camera{eye = {102.4, -420, 10}, target = {102.4, 102.4, 70}, up = {0, 0, -1}}
local tf = lodcast.tf.preset("ct-skin-bone")
local img = renderer:render(vol, {camera = camera, tf = tf, lod = {policy = "tf"}})
local path_object = lodcast.path.keyframes{{eye = {1, 0, 0}, target = {0, 0, 0}}, {eye = {0, 1, 0}, target = {0, 0, 0}}}

-- The module's tables, with the helpers loaded (lodcast.NAME loads on first use).
local modules = {
  lodcast = lodcast, ["lodcast.tf"] = lodcast.tf, ["lodcast.image"] = lodcast.image,
  ["lodcast.path"] = require "lodcast.path", ["lodcast.files"] = require "lodcast.files",
}
local _ = lodcast.sheet
local _ = lodcast.tf.window -- lodcast.tf's helpers load on first use

-- prefix in the document -> the object of that type
local objects = {vol = vol, r = renderer, img = img, tf = tf, cam = camera}

test("every function and table of the module is documented", function()
  local missing = {}
  for prefix, t in pairs(modules) do
    find_missing(missing, names(t), function(n) return qualified[prefix .. "." .. n] end, prefix)
  end
  expect_none(missing)
  expect(type(lodcast.sheet) == "function" and qualified["lodcast.sheet"], "lodcast.sheet")
end)

test("every method and property of each type is documented", function()
  local missing = {}
  for prefix, obj in pairs(objects) do
    local mt = getmetatable(obj)
    local all = names(mt.methods)
    for _, n in ipairs(names(mt.properties)) do all[#all + 1] = n end
    expect(#all > 0, "%s has no methods or properties", mt.__name)
    find_missing(missing, all, function(n) return qualified[prefix .. "." .. n] end, mt.__name .. " as " .. prefix)
  end
  local methods = names(getmetatable(path_object).__index)
  find_missing(missing, methods, function(n) return qualified["p." .. n] end, "path objects as p")
  expect_none(missing)
end)

-- The known options of a function, from the error an unknown key raises.
local function known_options(fn)
  local ok, err = pcall(fn)
  expect(not ok, "no error for an unknown option")
  local list = tostring(err):match("unknown option .- %(known: (.-)%)")
  expect(list, "no list of known options in %q", tostring(err))
  local keys = {}
  for key in list:gmatch("[^, ]+") do keys[#keys + 1] = key end
  return keys
end

test("every option of every function is documented", function()
  local bad = {no_such_option = true}
  local function with_bad(t)
    t.no_such_option = true
    return t
  end
  local image = lodcast.image.new(2, 2)
  local cases = {
    render = function() renderer:render(vol, with_bad{camera = camera, tf = tf}) end,
    lod = function() renderer:render(vol, {camera = camera, tf = tf, lod = bad}) end,
    reference = function() lodcast.reference(vol, with_bad{camera = camera, tf = tf}) end,
    select = function() lodcast.select(vol, with_bad{camera = camera, tf = tf}) end,
    renderer = function() lodcast.renderer(bad) end,
    preprocess = function() lodcast.preprocess(bad) end,
    camera = function() lodcast.camera(bad) end,
    tf = function() lodcast.tf(bad) end,
    ["path.orbit"] = function() lodcast.path.orbit(bad) end,
    ["path.keyframes"] = function() lodcast.path.keyframes(bad) end,
    ["path.keyframes key"] = function() lodcast.path.keyframes{with_bad{}, {}} end,
    sheet = function() lodcast.sheet(with_bad{images = {image}}) end,
    tfplot = function() lodcast.tfplot(vol, tf, bad) end,
    ["tf.window"] = function() lodcast.tf.window(with_bad{center = 0, width = 1}) end,
  }
  local missing = {}
  for fname, fn in pairs(cases) do find_missing(missing, known_options(fn), option_documented, "options of " .. fname) end
  expect_none(missing)
end)

-- Adds the string keys of t and of the tables inside it to `into`.
local function field_names(t, into)
  for k, v in pairs(t) do
    if type(k) == "string" then into[#into + 1] = k end
    if type(v) == "table" then field_names(v, into) end
  end
  return into
end

test("every field of the tables the module returns is documented", function()
  local block_fields, ctx_fields = {}, {}
  local sel = lodcast.select(vol, {camera = camera, tf = tf, policy = function(block, ctx)
    if #block_fields == 0 then
      field_names(block, block_fields)
      field_names(ctx, ctx_fields)
    end
    return 0
  end})
  local tables = {
    ["img.stats"] = field_names(img.stats, {}),
    selection = field_names(sel, {}),
    ["policy block"] = block_fields,
    ["policy ctx"] = ctx_fields,
    ["lodcast.diff"] = field_names(lodcast.diff(img, img), {}),
  }
  expect(img.stats.lod and #block_fields > 0, "nothing to walk")
  local missing = {}
  for what, list in pairs(tables) do find_missing(missing, list, function(n) return words[n] end, "fields of " .. what) end
  expect_none(missing)
end)

-- Resolves a chain from the document: nil and why when a part does not exist.
local results = {sel = lodcast.select(vol, {camera = camera, tf = tf})}
local function resolve(chain)
  local head, rest = chain:match("^([^.]+)%.(.*)$")
  if not head then return true end
  if head == "lodcast" then
    local t = lodcast
    for part in rest:gmatch("[^.]+") do
      if part:match("^%u+$") then return true end
      if type(t) ~= "table" then return true end -- a field of a result, beyond the module's tables
      local v = rawget(t, part)
      if v == nil and t == lodcast then
        v = modules["lodcast." .. part] or (part == "sheet" and lodcast.sheet)
        if v == nil and debug.getregistry()["lodcast." .. part] then return true end -- a type name
      end
      if v == nil then return nil, part end
      t = v
    end
    return true
  end
  local first = rest:match("^[^.]+")
  if first:match("^%u+$") then return true end
  local obj = objects[head]
  if obj then
    local mt = getmetatable(obj)
    return (mt.methods[first] or mt.properties[first]) and true, first
  end
  if head == "p" then return getmetatable(path_object).__index[first] and true, first end
  if results[head] then return results[head][first] ~= nil, first end
  return true
end

test("every name the document gives exists", function()
  local wrong = {}
  for _, chain in ipairs(chains) do
    local ok, part = resolve(chain)
    if not ok then wrong[#wrong + 1] = format("%s (no %s)", chain, part) end
  end
  expect(#wrong == 0, "docs/LUA.md names what the module lacks: %s", table.concat(wrong, ", "))
end)

test("the check itself: an undocumented name is found", function()
  expect(not qualified["vol.no_such_property"] and not qualified["lodcast.no_such_function"], "names not in the doc")
  expect(not resolve("vol.levels") and not resolve("lodcast.tf.names") and resolve("lodcast.Volume"),
         "resolve tells names that exist from ones that do not")
  expect(option_documented("camera") and not option_documented("no_such_option") and words.camera
         and not words.no_such_field, "documented options and fields are told from others")
end)

vol:close()
harness.finish()
