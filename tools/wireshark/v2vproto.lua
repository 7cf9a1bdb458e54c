-- v2vproto.lua: Wireshark / tshark plugin for the v2vproto V2V protocol.
--
-- What it does (spec/transport.md, WSM-013):
--   * takes over ethertype 0x88DC (Ethernet, and 802.11 behind LLC/SNAP) and
--     the v2vproto UDP port (default 51609), runs Wireshark's own WSMP
--     dissector, and when the WSMP PSID is the v2vproto PSID (default 0x4040)
--     hands the WSM data to Wireshark's IEEE 1609.2 dissector
--     ("ieee1609dot2.data") -- Wireshark 4.0 does that by itself only for
--     PSIDs 0x20 and 0x82;
--   * registers the "v2vproto" payload dissector in the "ieee1609dot2.psid"
--     table, so the payload of signed data is shown, and calls it directly for
--     unsecuredData (where Wireshark's 1609.2 dissector knows no PSID);
--   * decodes the first fields of the UPER V2vPdu: protocolVersion, message
--     type, and for a beacon stationId / generationTime / sequenceNumber /
--     validityMs, for a coordination message sender / generationTime /
--     sequenceNumber / initiator / transactionId / lifecycle / function.
--
-- Install: copy to ~/.local/lib/wireshark/plugins/ (Linux, macOS) or
-- %APPDATA%\Wireshark\plugins\ (Windows), or load it for one run with
--   tshark -X lua_script:v2vproto.lua -r capture.pcap
-- `v2v wireshark --path` prints where this file is installed.
-- Preferences (Edit > Preferences > Protocols > V2VPROTO, or
-- tshark -o v2vproto.psid:0x4040 -o v2vproto.udp_port:51609).
--
-- Written for the Lua API of Wireshark 4.0 (Lua 5.2; numbers are doubles,
-- exact to 2^53, enough for the 42-bit TimestampMs).

local PLUGIN_VERSION = "0.1.0"
set_plugin_info({
    version = PLUGIN_VERSION,
    description = "v2vproto: WSMP -> IEEE 1609.2 handoff for the v2vproto PSID, V2vPdu summary",
    author = "v2vproto",
    repository = "v2vproto tools/wireshark",
})

local DEFAULT_PSID = 0x4040
local DEFAULT_UDP_PORT = 51609
local ETHERTYPE_WSMP = 0x88DC

-- ---------------------------------------------------------------------------
-- Protocols and fields
-- ---------------------------------------------------------------------------

local v2v = Proto("v2vproto", "v2vproto V2V tactical PDU")
local v2v_wsm = Proto("v2vproto.wsm", "v2vproto WSMP handoff")

local MESSAGE_TYPES = { [0] = "beacon", [1] = "coordination" }
local LIFECYCLES = { [0] = "propose", [1] = "commit", [2] = "abort", [3] = "clear" }
local FUNCTIONS = {
    [0] = "yieldPass", [1] = "admission", [2] = "sequencing", [3] = "rejoin",
    [4] = "release", [5] = "priority", [6] = "contingency", [7] = "hazardClear",
}

local f = {
    version = ProtoField.uint8("v2vproto.version", "Protocol version", base.DEC),
    message = ProtoField.uint8("v2vproto.message", "Message type", base.DEC, MESSAGE_TYPES),
    message_name = ProtoField.string("v2vproto.message_name", "Message"),
    extension = ProtoField.bool("v2vproto.extension", "Extension alternative"),
    station_id = ProtoField.uint32("v2vproto.station_id", "Station ID", base.DEC),
    generation_time = ProtoField.uint64("v2vproto.generation_time", "Generation time (ms, TAI since 2004)", base.DEC),
    sequence = ProtoField.uint16("v2vproto.sequence", "Sequence number", base.DEC),
    validity_ms = ProtoField.uint16("v2vproto.validity_ms", "Validity (ms)", base.DEC),
    sender = ProtoField.uint32("v2vproto.sender", "Sender", base.DEC),
    initiator = ProtoField.uint32("v2vproto.initiator", "Initiator", base.DEC),
    transaction_id = ProtoField.uint32("v2vproto.transaction_id", "Transaction ID", base.DEC),
    lifecycle = ProtoField.uint8("v2vproto.lifecycle", "Lifecycle", base.DEC, LIFECYCLES),
    ["function"] = ProtoField.uint8("v2vproto.function", "Function", base.DEC, FUNCTIONS),
}
v2v.fields = {
    f.version, f.message, f.message_name, f.extension, f.station_id, f.generation_time,
    f.sequence, f.validity_ms, f.sender, f.initiator, f.transaction_id, f.lifecycle,
    f["function"],
}

local ef_truncated = ProtoExpert.new("v2vproto.truncated", "V2vPdu ends before its first fields",
    expert.group.MALFORMED, expert.severity.ERROR)
local ef_version = ProtoExpert.new("v2vproto.version.unknown", "Unknown V2vPdu protocol version",
    expert.group.PROTOCOL, expert.severity.WARN)
local ef_wsmp = ProtoExpert.new("v2vproto.wsm.malformed", "WSMP headers do not parse (v2vproto rules WSM-001..007)",
    expert.group.MALFORMED, expert.severity.ERROR)
local ef_dot2 = ProtoExpert.new("v2vproto.wsm.dot2_malformed", "WSM data is not a well-formed IEEE 1609.2 Ieee1609Dot2Data",
    expert.group.MALFORMED, expert.severity.ERROR)
v2v.experts = { ef_truncated, ef_version }
v2v_wsm.experts = { ef_wsmp, ef_dot2 }

v2v.prefs.psid = Pref.uint("PSID", DEFAULT_PSID, "WSMP / IEEE 1609.2 PSID of v2vproto frames")
v2v.prefs.udp_port = Pref.uint("UDP port", DEFAULT_UDP_PORT, "UDP port of the WSMP-over-UDP test encapsulation")

-- ---------------------------------------------------------------------------
-- UPER bit reading
-- ---------------------------------------------------------------------------

-- Read n bits (n <= 53) at bit position pos of tvb, MSB first.
local function read_bits(tvb, pos, n)
    local value = 0
    local whole = tvb:range(0)
    while n > 0 do
        local take = n > 24 and 24 or n
        value = value * (2 ^ take) + whole:bitfield(pos, take)
        pos = pos + take
        n = n - take
    end
    return value
end

-- The octets holding bits [pos, pos+n) of tvb.
local function bit_range(tvb, pos, n)
    local first = math.floor(pos / 8)
    local last = math.floor((pos + n - 1) / 8)
    return tvb(first, last - first + 1)
end

local function uint64_of(v)
    local hi = math.floor(v / 4294967296)
    return UInt64(v - hi * 4294967296, hi)
end

-- TimestampMs (TAI ms since 2004-01-01) as a UTC string; 5 leap seconds were
-- inserted between the epoch and 2017, none since.
local LEAPS = { { 1136073600, 1 }, { 1230768000, 2 }, { 1341100800, 3 }, { 1435708800, 4 }, { 1483228800, 5 } }
local function tai_ms_to_utc(ms)
    local tai_unix = 1072915200 + ms / 1000
    local leaps = 0
    for _, l in ipairs(LEAPS) do
        if tai_unix - l[2] >= l[1] then leaps = l[2] end
    end
    local secs = tai_unix - leaps
    local whole = math.floor(secs)
    return os.date("!%Y-%m-%dT%H:%M:%S", whole) .. string.format(".%03dZ", math.floor((secs - whole) * 1000 + 0.5) % 1000)
end

-- ---------------------------------------------------------------------------
-- The V2vPdu payload dissector
-- ---------------------------------------------------------------------------

local payload_seen = false -- set when the payload dissector ran for the frame being dissected

-- Fields of each root alternative, in order: name, bits, field, extensible enum?
local BEACON = {
    { "stationId", 32, f.station_id }, { "generationTime", 42, f.generation_time },
    { "sequenceNumber", 16, f.sequence }, { "validityMs", 16, f.validity_ms, offset = 1 },
}
local COORDINATION = {
    { "sender", 32, f.sender }, { "generationTime", 42, f.generation_time },
    { "sequenceNumber", 16, f.sequence }, { "initiator", 32, f.initiator },
    { "transactionId", 32, f.transaction_id },
    { "lifecycle", 2, f.lifecycle, enum = LIFECYCLES }, { "function", 3, f["function"], enum = FUNCTIONS },
}

function v2v.dissector(tvb, pinfo, tree)
    payload_seen = true
    local len = tvb:len()
    if len == 0 then return 0 end
    local item = tree:add(v2v, tvb(), "v2vproto V2vPdu")
    pinfo.cols.protocol = "V2V"
    local version = tvb(0, 1):uint()
    local vitem = item:add(f.version, tvb(0, 1))
    if version ~= 1 then vitem:add_proto_expert_info(ef_version) end
    local nbits = len * 8
    local pos = 8
    if nbits < pos + 2 then
        item:add_proto_expert_info(ef_truncated)
        pinfo.cols.info:set("V2V (truncated V2vPdu)")
        return len
    end
    local ext = read_bits(tvb, pos, 1)
    pos = pos + 1
    if ext == 1 then
        item:add(f.extension, bit_range(tvb, 8, 1), true)
        item:add(f.message_name, bit_range(tvb, 8, 1), "extension alternative")
        pinfo.cols.info:set("V2V extension message")
        return len
    end
    local choice = read_bits(tvb, pos, 1)
    item:add(f.message, bit_range(tvb, pos, 1), choice)
    pos = pos + 1
    local name = MESSAGE_TYPES[choice]
    item:add(f.message_name, bit_range(tvb, 9, 1), name)
    item:append_text(": " .. name)
    local layout = choice == 0 and BEACON or COORDINATION
    -- SEQUENCE preamble: extension bit, then one bit per OPTIONAL root field
    pos = pos + 1 + (choice == 0 and 0 or 4)
    local summary = { "V2V " .. name }
    for _, spec in ipairs(layout) do
        local fname, bits, field = spec[1], spec[2], spec[3]
        local width = bits + (spec.enum and 1 or 0)
        if pos + width > nbits then
            item:add_proto_expert_info(ef_truncated)
            break
        end
        local r = bit_range(tvb, pos, width)
        if spec.enum then
            if read_bits(tvb, pos, 1) == 1 then
                item:add(f.extension, r, true):append_text(" (" .. fname .. ")")
                break
            end
            pos = pos + 1
        end
        local value = read_bits(tvb, pos, bits) + (spec.offset or 0)
        pos = pos + bits
        if fname == "generationTime" then
            item:add(field, r, uint64_of(value)):append_text(" (" .. tai_ms_to_utc(value) .. ")")
        else
            item:add(field, r, value)
        end
        if fname == "stationId" or fname == "sender" then
            summary[#summary + 1] = "station=" .. string.format("%d", value)
        elseif fname == "sequenceNumber" then
            summary[#summary + 1] = "seq=" .. string.format("%d", value)
        elseif fname == "transactionId" then
            summary[#summary + 1] = "txn=" .. string.format("%d", value)
        elseif spec.enum then
            summary[#summary + 1] = spec.enum[value] or tostring(value)
        end
    end
    pinfo.cols.info:set(table.concat(summary, " "))
    return len
end

-- ---------------------------------------------------------------------------
-- WSMP headers (IEEE 1609.3-2016), enough to find the PSID and the WSM data
-- ---------------------------------------------------------------------------

-- 1609.3 8.1.3 length-and-count: value, next offset (nil on error)
local function length_count(tvb, off)
    if off >= tvb:len() then return nil end
    local b = tvb(off, 1):uint()
    if b < 0x80 then return b, off + 1 end
    if b >= 0xC0 or off + 2 > tvb:len() then return nil end
    return tvb(off, 2):uint() - 0x8000, off + 2
end

-- p-encoded PSID: psid, next offset (nil on error)
local function p_psid(tvb, off)
    if off >= tvb:len() then return nil end
    local b = tvb(off, 1):uint()
    local n, base_value, prefix
    if b < 0x80 then return b, off + 1
    elseif b < 0xC0 then n, base_value, prefix = 2, 0x80, 0x8000
    elseif b < 0xE0 then n, base_value, prefix = 3, 0x4080, 0xC00000
    elseif b < 0xF0 then n, base_value, prefix = 4, 0x204080, 0xE0000000
    else return nil end
    if off + n > tvb:len() then return nil end
    return tvb(off, n):uint() - prefix + base_value, off + n
end

local function skip_elements(tvb, off)
    local count
    count, off = length_count(tvb, off)
    if not count then return nil end
    for _ = 1, count do
        if off >= tvb:len() then return nil end
        local elen
        elen, off = length_count(tvb, off + 1)
        if not elen or off + elen > tvb:len() then return nil end
        off = off + elen
    end
    return off
end

-- psid, data offset, data length of a WSMP v3 packet (nil when it does not parse)
local function parse_wsmp(tvb)
    if tvb:len() < 4 then return nil end
    local first = tvb(0, 1):uint()
    if bit32.band(first, 0x07) ~= 3 then return nil end
    local off = 1
    if bit32.band(first, 0x08) ~= 0 then
        off = skip_elements(tvb, off)
        if not off then return nil end
    end
    if off >= tvb:len() then return nil end
    local tpid = tvb(off, 1):uint()
    if tpid > 1 then return nil end
    local psid
    psid, off = p_psid(tvb, off + 1)
    if not psid then return nil end
    if tpid == 1 then
        off = skip_elements(tvb, off)
        if not off then return nil end
    end
    local wlen
    wlen, off = length_count(tvb, off)
    if not wlen or off + wlen > tvb:len() then return nil end
    return psid, off, wlen
end

-- OER Ieee1609Dot2Data with content unsecuredData: offset and length of the octets
local function unsecured_data(tvb)
    if tvb:len() < 3 or tvb(0, 1):uint() ~= 3 or tvb(1, 1):uint() ~= 0x80 then return nil end
    local b = tvb(2, 1):uint()
    if b < 0x80 then
        if 3 + b > tvb:len() then return nil end
        return 3, b
    end
    local n = b - 0x80
    if n < 1 or n > 3 or 3 + n > tvb:len() then return nil end
    local l = tvb(3, n):uint()
    if 3 + n + l > tvb:len() then return nil end
    return 3 + n, l
end

-- Wireshark 4.0 registers WSMP in the ethertype table without a dissector
-- name, so take its handle from there before we replace it.
local ethertype_table = DissectorTable.get("ethertype")
local wsmp_dissector = ethertype_table:get_dissector(ETHERTYPE_WSMP)
local dot2_dissector = Dissector.get("ieee1609dot2.data")

-- Wireshark's dissectors throw on malformed input; Dissector:call turns that
-- into a Lua error (after marking the packet malformed).  Catch it so that a
-- broken frame reads as malformed, not as a bug in this plugin.
local function call_safely(dissector, tvb, pinfo, tree)
    local ok, result = pcall(dissector.call, dissector, tvb, pinfo, tree)
    if ok then return result end
    return nil
end

function v2v_wsm.dissector(tvb, pinfo, tree)
    local consumed = call_safely(wsmp_dissector, tvb, pinfo, tree)
    local psid, off, wlen = parse_wsmp(tvb)
    if not psid or not consumed then
        -- Wireshark's WSMP dissector has shown what it could; say why we stop.
        tree:add(v2v_wsm, tvb()):add_proto_expert_info(ef_wsmp)
        return tvb:len()
    end
    if psid ~= v2v.prefs.psid then return consumed end
    local data = tvb(off, wlen):tvb("WSM data")
    payload_seen = false
    if not call_safely(dot2_dissector, data, pinfo, tree) then
        tree:add(v2v_wsm, tvb(off, wlen)):add_proto_expert_info(ef_dot2)
        return tvb:len()
    end
    if not payload_seen then
        -- unsecuredData: 1609.2 has no PSID to dispatch on; we know it from WSMP.
        local uoff, ulen = unsecured_data(data)
        if uoff and ulen > 0 then
            v2v.dissector(data(uoff, ulen):tvb(), pinfo, tree)
        end
    end
    return tvb:len()
end

-- ---------------------------------------------------------------------------
-- Registration
-- ---------------------------------------------------------------------------

local registered_psid, registered_port

local function register()
    local psid_table = DissectorTable.get("ieee1609dot2.psid")
    local udp_table = DissectorTable.get("udp.port")
    if registered_psid then psid_table:remove(registered_psid, v2v) end
    if registered_port then udp_table:remove(registered_port, v2v_wsm) end
    registered_psid = v2v.prefs.psid
    registered_port = v2v.prefs.udp_port
    psid_table:add(registered_psid, v2v)
    if registered_port ~= 0 then udp_table:add(registered_port, v2v_wsm) end
end

function v2v.prefs_changed()
    register()
end

ethertype_table:add(ETHERTYPE_WSMP, v2v_wsm)
register()
