#!/usr/bin/env bash
# Test credentials for DDS Security (OMG DDS Security 1.1, Cyclone's builtin plugins), made
# with openssl. NOT for deployment: keys are unencrypted and live beside the certificates.
#
#   make_test_certs.sh OUT_DIR [AGENT...]     (agents default to: agent1 agent2)
#
# OUT_DIR gets:
#   identity_ca.pem, permissions_ca.pem     the two CAs every agent trusts (keys beside them)
#   governance.p7s                          domain rules, signed by the permissions CA:
#                                           authenticated participants only, discovery and
#                                           liveliness encrypted, the feature topic encrypted,
#                                           the BSM topic signed (public content, authentic)
#   <agent>_cert.pem, <agent>_key.pem       identity of each agent, signed by the identity CA
#   <agent>_permissions.p7s                 what it may publish and subscribe (s2d_v2x_*)
#   rogue_ca.pem, rogue_cert.pem, rogue_key.pem, rogue_permissions.p7s
#                                           an attacker's look-alike set from its own CA
set -euo pipefail
out="$1"
shift
agents=("$@")
[ ${#agents[@]} -gt 0 ] || agents=(agent1 agent2)
mkdir -p "$out"
cd "$out"
days=3650
subj_base="/C=DE/O=select2drive"

ca() {  # ca NAME CN
  openssl ecparam -name prime256v1 -genkey -noout -out "$1_key.pem"
  openssl req -x509 -new -key "$1_key.pem" -sha256 -days "$days" -subj "$subj_base/CN=$2" -out "$1.pem"
}

identity() {  # identity NAME CA
  openssl ecparam -name prime256v1 -genkey -noout -out "$1_key.pem"
  openssl req -new -key "$1_key.pem" -subj "$subj_base/CN=$1" -out "$1.csr"
  openssl x509 -req -in "$1.csr" -CA "$2.pem" -CAkey "$2_key.pem" -CAcreateserial -sha256 -days "$days" \
    -out "$1_cert.pem" 2>/dev/null
  rm -f "$1.csr"
}

sign() {  # sign IN OUT CA
  openssl smime -sign -in "$1" -text -out "$2" -signer "$3.pem" -inkey "$3_key.pem"
}

permissions_xml() {  # permissions_xml AGENT
  cat <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$1">
      <subject_name>C=DE,O=select2drive,CN=$1</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2035-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
        <publish><topics><topic>s2d_v2x_*</topic></topics><partitions><partition>*</partition></partitions></publish>
        <subscribe><topics><topic>s2d_v2x_*</topic></topics><partitions><partition>*</partition></partitions></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
}

topic_rule() {  # topic_rule TOPIC DATA_PROTECTION
  cat <<XML
        <topic_rule>
          <topic_expression>$1</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>$2</metadata_protection_kind>
          <data_protection_kind>$2</data_protection_kind>
        </topic_rule>
XML
}

cat >governance.xml <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
$(topic_rule s2d_v2x_features ENCRYPT)
$(topic_rule s2d_v2x_bsm SIGN)
$(topic_rule '*' ENCRYPT)
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML

ca identity_ca "s2d test identity CA"
ca permissions_ca "s2d test permissions CA"
sign governance.xml governance.p7s permissions_ca
for a in "${agents[@]}"; do
  identity "$a" identity_ca
  permissions_xml "$a" >"${a}_permissions.xml"
  sign "${a}_permissions.xml" "${a}_permissions.p7s" permissions_ca
done

# The attacker: the same file names and subject style, its own CA for everything.
ca rogue_ca "s2d test identity CA"
identity rogue rogue_ca
permissions_xml rogue >rogue_permissions.xml
sign rogue_permissions.xml rogue_permissions.p7s rogue_ca
sign governance.xml rogue_governance.p7s rogue_ca
echo "test credentials in $out: ${agents[*]} and rogue"
