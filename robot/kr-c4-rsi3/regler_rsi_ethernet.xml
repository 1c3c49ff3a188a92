<ROOT>
   <CONFIG>
      <IP_NUMBER>192.168.1.100</IP_NUMBER>   <!-- the PC running `regler serve` -->
      <PORT>59152</PORT>   <!-- regler serve --port -->
      <SENTYPE>ImFree</SENTYPE>   <!-- regler serve --sen-type -->
      <ONLYSEND>FALSE</ONLYSEND>
   </CONFIG>
   <SEND>
      <ELEMENTS>
         <ELEMENT TAG="DEF_RIst" TYPE="DOUBLE" INDX="INTERNAL" />
         <ELEMENT TAG="DEF_RSol" TYPE="DOUBLE" INDX="INTERNAL" />
         <ELEMENT TAG="DEF_AIPos" TYPE="DOUBLE" INDX="INTERNAL" />
         <ELEMENT TAG="DEF_ASPos" TYPE="DOUBLE" INDX="INTERNAL" />
         <ELEMENT TAG="DEF_Delay" TYPE="LONG" INDX="INTERNAL" />
      </ELEMENTS>
   </SEND>
   <RECEIVE>
      <ELEMENTS>
         <ELEMENT TAG="Stop" TYPE="BOOL" INDX="1" HOLDON="0" />   <!-- 1: regler serve tells the robot to stop -->
         <ELEMENT TAG="AK.A1" TYPE="DOUBLE" INDX="2" HOLDON="1" />
         <ELEMENT TAG="AK.A2" TYPE="DOUBLE" INDX="3" HOLDON="1" />
         <ELEMENT TAG="AK.A3" TYPE="DOUBLE" INDX="4" HOLDON="1" />
         <ELEMENT TAG="AK.A4" TYPE="DOUBLE" INDX="5" HOLDON="1" />
         <ELEMENT TAG="AK.A5" TYPE="DOUBLE" INDX="6" HOLDON="1" />
         <ELEMENT TAG="AK.A6" TYPE="DOUBLE" INDX="7" HOLDON="1" />
      </ELEMENTS>
   </RECEIVE>
</ROOT>
