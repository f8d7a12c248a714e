// Decodes CAN frames with the npm package candied and a DBC file, for can_dbc_test.
// usage: node can_dbc_decode.js DBC NODE_MODULES_DIR < lines "id<TAB>length<TAB>hex data"
//        (tshark -T fields -e can.id -e can.len -e data.data)
// prints a JSON array: [{"id": 768, "name": "RHPOS_Position", "signals": {"PosX": 123.456, ...}}, ...]
'use strict';
const fs = require('fs');
const path = require('path');
const {Dbc, Can} = require(path.join(process.argv[3], 'candied'));

const dbc = new Dbc();
const database = dbc.load(fs.readFileSync(process.argv[2], 'utf8'));
const can = new Can();
can.database = database;

const out = [];
for (const line of fs.readFileSync(0, 'utf8').split('\n')) {
  if (!line.trim()) continue;
  const [idText, lengthText, hex] = line.trim().split(/\s+/);
  const id = idText.startsWith('0x') ? parseInt(idText, 16) : parseInt(idText, 10);
  const bytes = (hex.replace(/:/g, '').match(/../g) || []).map((b) => parseInt(b, 16));
  if (bytes.length !== parseInt(lengthText, 10)) throw new Error(`length ${lengthText} but ${bytes.length} bytes: ${line}`);
  const message = can.decode(can.createFrame(id, bytes));
  if (!message) {
    out.push({id, name: null, signals: {}});
    continue;
  }
  const signals = {};
  for (const [name, s] of message.boundSignals) signals[name] = s.value;
  out.push({id, name: message.name, signals});
}
process.stdout.write(JSON.stringify(out) + '\n');
